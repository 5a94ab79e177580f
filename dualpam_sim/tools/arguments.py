"""argparse types shared by the ``dualpam`` subcommands' options."""
import argparse

from dualpam_sim.physics.plant_config import SEED_MAX

__all__ = ['positive_int', 'seed']


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None


def seed(text: str) -> int:
    """``--seed`` `text` as an int within 0 .. `SEED_MAX`, the plant node's ``seed`` range (a
    seed every command takes, so a run of ``dualpam experiment`` can be repeated on the
    graph)."""
    value = _integer(text)
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f'{value} is not within 0 .. {SEED_MAX}')
    return value


def positive_int(text: str) -> int:
    """An int >= 1 (a count of workers), refused by the parser, before a command starts."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f'{value} is not a positive integer')
    return value
