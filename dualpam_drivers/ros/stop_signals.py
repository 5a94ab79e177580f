"""SIGINT, SIGTERM and SIGHUP as a stop request, for the whole life of a node process.

Python's defaults end a process badly: SIGINT raises KeyboardInterrupt wherever the main thread
is (a traceback, exit code -2 from the re-raised signal), SIGTERM kills it without cleanup
(-15), and while the interpreter finalises, after it has reset its handlers, either signal
kills it outright.  Under ``ros2 launch`` a node usually gets two SIGINTs close together (the
terminal's Ctrl-C reaches the whole process group, then launch sends its own), so the second
one regularly lands in that last window.

So a node process catches the stop signals as early as it can (`stop_request`, before rclpy
and the node modules are imported: `dualpam_drivers.ros.executable`), lets its loop end on the
request and its nodes close (the DAQ driver vents both PAMs there), and ignores them once it
is done (`ignore_stop_signals`), before the interpreter finalises.

SIGHUP (the terminal that started the node was closed) is a stop request too: by default it
would kill the process without cleanup, and the driver would leave the valves where they were.
A process started with SIGHUP ignored (``nohup``, a daemon) keeps ignoring it.

No rclpy here: this module is imported before rclpy is.
"""
import signal

__all__ = ['STOP_SIGNALS', 'StopRequest', 'ignore_stop_signals', 'stop_request']

#: The signals that ask a node process to stop (SIGHUP only if it is not ignored at start).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StopRequest:
    """Records the first stop signal; calling it says whether a stop was requested."""

    def __init__(self) -> None:
        self.signal = None

    def __call__(self) -> bool:
        return self.signal is not None

    def _handle(self, signum, _frame):
        if self.signal is None:
            self.signal = signal.Signals(signum)


_REQUEST = None


def stop_request() -> StopRequest:
    """The process's `StopRequest`, catching the stop signals from the first call on.

    Signal handlers belong to the process, so there is one request per process: every later
    call returns the same object, and a signal caught before (during imports, say) stays
    requested.  Call it from the main thread.
    """
    global _REQUEST
    if _REQUEST is None:
        _REQUEST = StopRequest()
        for sig in STOP_SIGNALS:
            if sig == signal.SIGHUP and signal.getsignal(sig) == signal.SIG_IGN:
                continue                                 # nohup: the hangup stays ignored
            signal.signal(sig, _REQUEST._handle)
    return _REQUEST


def ignore_stop_signals() -> None:
    """Ignore every stop signal from now on (a node process that has finished its work)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
