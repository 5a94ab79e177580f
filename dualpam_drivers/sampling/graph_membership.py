"""Which messages belong to this graph: the graph identity every sampled message carries (pure).

A run of the node graph has an identity, a short token drawn at start (`draw_graph_id`).  Every
sampled message of the graph (analog inputs and outputs, angle, pressures, reference, P_d,
K_P, valve commands) carries it in ``header.frame_id``; the graph has no TF frames, so the
field is free.  A node accepts a sample only when it carries its own graph's identity: a
message of another graph (a second simulation in the same domain, a bag replayed by
``player``, a stray ``ros2 topic pub``) is dropped before it reaches a loop's state or the
driver's pairing, counted, and reported once.

Where the identity comes from: the ``graph_id`` parameter (read-only) of every node.  The
``dualpam`` commands and the launch files draw one per run and give it to every node.  A node
started on its own with ``graph_id`` empty learns it: the driver draws one and announces it,
latched, on ``daq_driver/graph_id``; every other node adopts the first announcement it hears,
and until then drops every sample (as not yet its graph's).

`GraphMembership` is that policy, with no ROS: ``admit(frame_id)`` says what to do with one
message, ``adopt(identity)`` what to do with one announcement.
"""
import enum
import re
import secrets
from dataclasses import dataclass

from dualpam_drivers.parameters import ParamSpec

__all__ = ['Admission', 'GRAPH_ID_PATTERN', 'GraphConfig', 'GraphMembership', 'SPECS',
           'check_graph_id', 'draw_graph_id']

#: A graph identity: 1-64 of letters, digits, '_' and '-' ('' in the parameter: learn it).
GRAPH_ID_PATTERN = re.compile(r'[A-Za-z0-9_-]{1,64}')
#: Bytes of randomness in a drawn identity (16 hex digits: two runs never share one).
_DRAWN_BYTES = 8
#: Foreign identities kept for the report (a flood of random ones costs no memory).
_FOREIGN_IDS_KEPT = 8

#: The parameter every node of the graph declares.
SPECS = (
    ParamSpec('graph_id', '', "This run's graph identity, carried in header.frame_id of every "
              "sampled message (1-64 of A-Z a-z 0-9 _ -); '': the driver draws one, the other "
              'nodes adopt the one the driver announces', read_only=True),
)


def check_graph_id(text: str) -> str:
    """`text` if it is a valid graph identity, else ValueError with the reason."""
    if not isinstance(text, str) or not GRAPH_ID_PATTERN.fullmatch(text):
        raise ValueError(f'graph_id must be 1-64 of A-Z a-z 0-9 _ -, got {text!r}')
    return text


def draw_graph_id() -> str:
    """A fresh graph identity: 16 random hex digits."""
    return secrets.token_hex(_DRAWN_BYTES)


@dataclass(frozen=True)
class GraphConfig:
    """The node's graph identity as given ('' : to be drawn by the driver, adopted elsewhere)."""

    graph_id: str = ''

    def __post_init__(self) -> None:
        if self.graph_id:
            check_graph_id(self.graph_id)

    @classmethod
    def from_values(cls, values: dict) -> 'GraphConfig':
        """Build from ``{'graph_id': ...}``; ValueError with the reason."""
        return cls(values['graph_id'])


class Admission(enum.Enum):
    """What to do with one message."""

    OURS = 'ours'                    #: this graph's: process it
    WAITING = 'waiting'              #: the identity is not known yet: drop it
    FOREIGN = 'foreign'              #: another graph's: drop it, count it
    FIRST_FOREIGN = 'first_foreign'  #: the first foreign message: drop it, count it, report it


class GraphMembership:
    """The identity of this node's graph, and the admission of messages by it.

    Parameters
    ----------
    identity : str
        The graph's identity, or '' when it is to be adopted from the first announcement.
    """

    def __init__(self, identity: str = '') -> None:
        self.identity = check_graph_id(identity) if identity else ''
        self.foreign = 0             #: foreign messages dropped
        self.foreign_ids: set[str] = set()   #: the first few foreign identities seen

    @property
    def known(self) -> bool:
        """The identity is known (given, drawn or adopted)."""
        return bool(self.identity)

    def adopt(self, announced: str) -> Admission:
        """An announcement of `announced`: adopted if none is known yet (OURS), the same
        identity again (OURS), or another graph's (FOREIGN / FIRST_FOREIGN, counted)."""
        if not self.identity and GRAPH_ID_PATTERN.fullmatch(announced or ''):
            self.identity = announced
            return Admission.OURS
        return self.admit(announced)

    def admit(self, frame_id: str) -> Admission:
        """A message whose ``header.frame_id`` is `frame_id`: this graph's, or to be dropped."""
        if frame_id == self.identity and frame_id:
            return Admission.OURS
        if not self.identity:
            return Admission.WAITING
        self.foreign += 1
        first = self.foreign == 1
        if len(self.foreign_ids) < _FOREIGN_IDS_KEPT:
            self.foreign_ids.add(frame_id)
        return Admission.FIRST_FOREIGN if first else Admission.FOREIGN
