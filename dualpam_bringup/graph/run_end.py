"""How a run of the node graph ended, and the exit code each ending gives.

`dualpam sim` and `dualpam main` end in one of these ways, always after the DAQ driver (or, if
the driver itself died, the supervising command on the simulated link) vented both PAMs:

- finished: the plant produced its ``duration_s`` of samples; exit code 0;
- stopped by a signal: SIGINT (Ctrl-C) or SIGTERM; exit code 128 + the signal number (130,
  143), as a shell reports a command a signal ended, so that a script can tell an interrupted
  run (whose bag is incomplete) from a finished one;
- a fault: a node died or raised, the recorder died, the wall-clock limit passed; exit code 1
  (`EXIT_FAULT`), with one line saying what happened;
- bad input (`dualpam_drivers.errors.CommandError`): exit code 2, before anything ran.
"""
import signal
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = ['EXIT_FAULT', 'RunEnd', 'exit_description', 'fault', 'finished', 'stopped_by',
           'with_exit_codes']

#: Exit code of a run that a fault ended (a dead or failing node, a timeout).
EXIT_FAULT = 1


@dataclass(frozen=True)
class RunEnd:
    """How a run ended: the process exit code and one line for the user ('' if finished)."""

    code: int
    line: str = ''

    @property
    def finished(self) -> bool:
        """The run reached its end (exit code 0)."""
        return self.code == 0


def finished() -> RunEnd:
    """The plant produced all its samples."""
    return RunEnd(0)


def stopped_by(signum: int) -> RunEnd:
    """A stop signal (SIGINT, SIGTERM, SIGHUP) ended the run: exit code 128 + `signum`."""
    return RunEnd(128 + int(signum), f'stopped by {signal.Signals(signum).name}')


def fault(line: str) -> RunEnd:
    """A fault ended the run; `line` says which (one line)."""
    return RunEnd(EXIT_FAULT, line)


def exit_description(returncode: int) -> str:
    """A child's `subprocess.Popen.returncode` in words: ``exit code 3``, ``killed by SIGKILL``."""
    if returncode < 0:
        try:
            return f'killed by {signal.Signals(-returncode).name}'
        except ValueError:
            return f'killed by signal {-returncode}'
    return f'exit code {returncode}'


def with_exit_codes(end: RunEnd, codes: Mapping[str, int]) -> RunEnd:
    """`end`, or a fault naming the nodes that exited with errors if the run had finished.

    `codes` maps each node's name to its `subprocess.Popen.returncode`. A run that a signal or
    a fault ended keeps its own ending: its nodes' exit codes are expected to say so too.
    """
    if not end.finished:
        return end
    bad = [f'{name} ({exit_description(code)})' for name, code in codes.items() if code]
    return fault('nodes exited with errors: ' + ', '.join(bad)) if bad else end
