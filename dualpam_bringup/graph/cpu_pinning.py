"""CPU pinning of the graph's processes: ``dualpam sim --pin CPUS`` (and ``bench graph``).

The critical processes (`node_table.CRITICAL`: plant, DAQ driver, pressure loops) run on the
CPUs given, every other node on the CPUs left (of those this process may use); with none left
the others are not pinned.  Each process is started under ``taskset -c`` (util-linux, as
``chrt`` for ``--rt-priority``), so the affinity holds from its first instruction and its
threads (the middleware's receive threads) inherit it.  On a lab PC, give the critical set
cores of its own and keep the rest of the system off them (doc/benchmarks.md, "What a lab PC
needs").
"""
import argparse
import os

from dualpam_bringup.node_table import CRITICAL
from dualpam_drivers.errors import CommandError

__all__ = ['add_pin_option', 'allowed_cpus', 'other_cpus', 'pin_cpus', 'pin_prefix']


def add_pin_option(parser: argparse.ArgumentParser) -> None:
    """The ``--pin CPUS`` option."""
    parser.add_argument('--pin', default='', metavar='CPUS',
                        help="separate processes: CPUs of plant, daq_driver and pressure loops "
                             "('1', '2,3', '2-3', or 'auto': the last CPU), the other nodes on "
                             "the rest; --processes one: the CPUs of the whole process; '': no "
                             "pinning")


def allowed_cpus() -> tuple[int, ...]:
    """The CPUs this process may run on (its affinity), sorted."""
    return tuple(sorted(os.sched_getaffinity(0)))


def pin_cpus(text: str) -> tuple[int, ...]:
    """The CPUs of ``--pin`` `text`, sorted; () for ''.

    Raises
    ------
    CommandError
        For a malformed list, or a CPU this process may not use.
    """
    text = text.strip()
    if not text:
        return ()
    allowed = allowed_cpus()
    if text == 'auto':
        return (allowed[-1],)
    cpus = set()
    try:
        for part in text.split(','):
            lo, _, hi = part.partition('-')
            first, last = int(lo), int(hi or lo)
            if first < 0 or last < first:
                raise ValueError
            cpus.update(range(first, last + 1))
    except ValueError:
        raise CommandError(f"--pin takes CPUs like '1', '2,3' or '2-3' (or 'auto'), got "
                           f"'{text}'") from None
    missing = sorted(cpus - set(allowed))
    if missing:
        raise CommandError(f"--pin: CPU {missing[0]} is not available here (allowed: "
                           f"{','.join(map(str, allowed))})")
    return tuple(sorted(cpus))


def other_cpus(cpus: tuple[int, ...]) -> tuple[int, ...]:
    """The allowed CPUs outside `cpus` (where the non-critical nodes go)."""
    return tuple(c for c in allowed_cpus() if c not in cpus)


def pin_prefix(exe: str, cpus: tuple[int, ...]) -> list[str]:
    """``taskset -c LIST`` for node executable `exe` under pinning `cpus` ([] for none)."""
    if not cpus:
        return []
    target = cpus if exe in CRITICAL else other_cpus(cpus)
    return ['taskset', '-c', ','.join(map(str, target))] if target else []
