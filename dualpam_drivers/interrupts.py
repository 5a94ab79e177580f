"""SIGINT and SIGTERM during a command: stop at once, leave nothing half-written, say so.

A command that reads input and writes files (``dualpam score``, ``dualpam experiment demo``)
runs its work under `run_interruptible`.  While it runs, the first SIGINT or SIGTERM raises
`Interrupted` (a `KeyboardInterrupt`) in the main thread, so every ``finally`` and context
manager cleans up (the staged outputs are removed); later signals are ignored until the
cleanup is over.  The command then prints one line, ``<prog>: interrupted by SIGINT`` (and
what was left), and returns 128 + the signal number: 130 for SIGINT, 143 for SIGTERM, the
code a shell gives a process ended by that signal, so a script tells an interruption from a
refused input (2, `dualpam_drivers.errors.EXIT_USAGE`).

A library that turns any exception into its own error cannot hide the interruption: rclpy's
deserialisation reports a KeyboardInterrupt raised inside it as a failed conversion, which the
bag reader reports as an undecodable message.  So a `CommandError` that escapes after a signal
was caught is reported as the interruption, never as bad data.  A library that swallows the
exception outright cannot hide it either: `raise_if_interrupted` raises it again, and a
command calls it before it commits its outputs
(`dualpam_control.evaluation.output_files.staged_outputs` does).

Code that a signal must not cut in half (a worker process half started: its pipe closed
before it read its task, the pool's thread not yet running when the pool is shut down) runs
in a `deferred` block: a signal caught there is raised when the block ends.
"""
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from dualpam_drivers.errors import CommandError

__all__ = ['INTERRUPT_SIGNALS', 'Interrupted', 'deferred', 'interruptible',
           'raise_if_interrupted', 'run_interruptible']

#: The signals that interrupt a command.
INTERRUPT_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Signals caught by the innermost `interruptible` block (None outside any).
_caught: list | None = None
#: How many `deferred` blocks are open: while any is, a signal is caught but not raised.
_deferring = 0


class Interrupted(KeyboardInterrupt):
    """A command interrupted by a signal; ``str()`` is ``interrupted by SIGINT``.

    Attributes
    ----------
    signal : signal.Signals
        The signal that interrupted it.
    exit_code : int
        128 + the signal number (130 for SIGINT, 143 for SIGTERM).
    """

    def __init__(self, signum: int) -> None:
        self.signal = signal.Signals(signum)
        super().__init__(f'interrupted by {self.signal.name}')

    @property
    def exit_code(self) -> int:
        """128 + the signal number."""
        return 128 + int(self.signal)


@contextmanager
def interruptible() -> Iterator[None]:
    """Raise `Interrupted` in the block on the first SIGINT or SIGTERM (see the module).

    The previous handlers come back when the block ends.  Outside the main thread (where
    Python cannot set handlers) the block runs with the handlers as they are.
    """
    global _caught
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught, outer = [], _caught

    def handler(signum, _frame):
        if not caught:           # later signals: let the cleanup of the first one finish
            caught.append(signum)
            if not _deferring:
                raise Interrupted(signum)

    previous = {sig: signal.signal(sig, handler) for sig in INTERRUPT_SIGNALS}
    _caught = caught
    try:
        yield
    except CommandError:
        if caught:
            raise Interrupted(caught[0]) from None
        raise
    finally:
        _caught = outer
        for sig, old in previous.items():
            signal.signal(sig, old)


@contextmanager
def deferred() -> Iterator[None]:
    """Hold an interruption until the block ends, then raise it (`Interrupted`).

    The signal is still caught at once (later ones are ignored as usual); only the raise
    waits.  Blocks nest; outside any `interruptible` block this does nothing.
    """
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
    if not _deferring:
        raise_if_interrupted()


def raise_if_interrupted() -> None:
    """Raise `Interrupted` again if the current `interruptible` block caught a signal (one
    that a library may have swallowed); nothing outside such a block."""
    if _caught:
        raise Interrupted(_caught[0])


def run_interruptible(prog: str, work: Callable[[], int], left: str = 'no output written') -> int:
    """``work()`` under `interruptible`; its exit code, or 128 + signal after one line.

    Parameters
    ----------
    prog : str
        Program name for the line, e.g. ``'dualpam score'``.
    work : callable
        The command's work; returns its exit code (raises `CommandError` for bad input).
    left : str
        What an interruption leaves, for the line.

    Returns
    -------
    int
        ``work()``'s exit code, or `Interrupted.exit_code` after printing
        ``<prog>: interrupted by SIGINT; <left>`` to stderr.
    """
    try:
        with interruptible():
            return work()
    except Interrupted as exc:
        print(f'{prog}: {exc}; {left}', file=sys.stderr)
        return exc.exit_code
