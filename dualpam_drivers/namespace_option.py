"""``--namespace NAME``, the option of every command that runs, records or reads a graph in a
namespace of its own (`topics.check_namespace`: refused by the parser, in one line)."""
import argparse

from dualpam_drivers.topics import check_namespace

__all__ = ['GRAPH_HELP', 'add_namespace_option', 'namespace_argument']

#: The option's help for a command that starts a graph.
GRAPH_HELP = ('push every node and topic of the graph into /NAME (several actuators in one DDS '
              'domain); default: the root namespace')


def namespace_argument(text: str) -> str:
    """``--namespace``'s value as an absolute namespace; argparse's error for a bad one."""
    try:
        return check_namespace(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_namespace_option(parser: argparse.ArgumentParser, help: str = GRAPH_HELP) -> None:
    """Add ``--namespace NAME`` (default ``/``, the root) to `parser`."""
    parser.add_argument('--namespace', type=namespace_argument, default='/', metavar='NAME',
                        help=help)
