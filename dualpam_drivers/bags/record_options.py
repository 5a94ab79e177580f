"""The recorder's parameters (`RECORD_PARAMS`) and the validated options they build
(`RecordOptions`).

Pure, so tools and tests read the table without rclpy; the ``recorder`` node
(`dualpam_drivers.nodes.recorder`) declares it.  Every parameter is read-only: they fix the bag
at start-up.  Lists are node parameters as comma (or blank) separated strings: ``topics`` and
``parameters_of`` names, ``custom_data`` ``key=value`` items.
"""
import dataclasses
import re
import time
from collections.abc import Mapping

from dualpam_drivers.parameters import ParamSpec

__all__ = ['RECORD_PARAMS', 'RecordOptions', 'default_bag_name', 'split_names']


def split_names(text: str) -> tuple[str, ...]:
    """The names of a string parameter that lists them, comma- or space-separated."""
    return tuple(t for t in re.split(r'[,\s]+', text) if t)


def _parse_custom_data(text: str) -> dict[str, str]:
    pairs = {}
    for item in split_names(text):
        key, sep, value = item.partition('=')
        if not sep or not key:
            raise ValueError(f"custom_data items are key=value, got '{item}'")
        pairs[key] = value
    return pairs


def default_bag_name(now: float | None = None) -> str:
    """rosbag2's default bag directory name, ``rosbag2_YYYY_MM_DD-HH_MM_SS`` (local time of
    `now`, s since the epoch; the current time when omitted)."""
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(now))


@dataclasses.dataclass(frozen=True)
class RecordOptions:
    """What and where to record; validated on construction.

    Attributes
    ----------
    output : str
        Bag directory to create ('' = `default_bag_name` in the cwd).
    topics : tuple of str
        Topics to record (`dualpam_drivers.bags.topic_selection`).
    regex : str
        Also record topics matching this Python regular expression (``re.search``).
    exclude_regex : str
        Never record topics matching this.
    duration_s : float
        Stop after this many seconds (0 = until SIGINT/SIGTERM).
    drain_period_s : float
        Period of the take-everything pass, s.
    discovery_period_s : float
        Period of graph introspection for new topics, s.
    flush_period_s : float
        Longest time data stays in memory before it is in the file, s (the crash loss bound).
    queue_depth : int
        Keep-last depth of each subscription, messages (500 = 1 s at 500 Hz).
    compression : str
        MCAP chunk compression, 'zstd' or 'none'.
    custom_data : tuple of (str, str)
        metadata.yaml ``custom_data`` entries.
    parameters_of : tuple of str
        Nodes whose parameters are copied into ``custom_data``
        (`dualpam_drivers.bags.parameter_snapshot`); absolute names.
    graph_only : bool
        Record the dualpam graph of the recorder's own namespace only: which topics and
        messages in `dualpam_drivers.bags.topic_selection`, which nodes' parameters in
        `dualpam_drivers.bags.parameter_snapshot`.
    """

    output: str = ''
    topics: tuple = ()
    regex: str = ''
    exclude_regex: str = ''
    duration_s: float = 0.0
    drain_period_s: float = 0.01
    discovery_period_s: float = 0.25
    flush_period_s: float = 0.5
    queue_depth: int = 500
    compression: str = 'zstd'
    custom_data: tuple = ()
    parameters_of: tuple = ('/reference',)
    graph_only: bool = False

    def __post_init__(self) -> None:
        for name in ('regex', 'exclude_regex'):
            try:
                re.compile(getattr(self, name))
            except re.error as exc:
                raise ValueError(f'{name} is not a valid regular expression: {exc}') from None
        object.__setattr__(self, 'topics', tuple(self.topics))
        object.__setattr__(self, 'parameters_of', tuple(
            n if n.startswith('/') else '/' + n for n in self.parameters_of))
        object.__setattr__(self, 'custom_data', tuple(dict(self.custom_data).items()))
        for spec in RECORD_PARAMS:
            if spec.name not in ('topics', 'custom_data', 'parameters_of'):
                spec.check(getattr(self, spec.name))

    def parameter_values(self) -> dict[str, object]:
        """These options as ``{parameter name: value}`` of `RECORD_PARAMS` (strings for lists),
        the inverse of `from_parameters`."""
        values = dataclasses.asdict(self)
        values['topics'] = ','.join(self.topics)
        values['custom_data'] = ','.join(f'{k}={v}' for k, v in self.custom_data)
        values['parameters_of'] = ','.join(self.parameters_of)
        return {spec.name: values[spec.name] for spec in RECORD_PARAMS}

    @classmethod
    def from_parameters(cls, values: Mapping[str, object]) -> 'RecordOptions':
        """Build from the node's parameter values (strings for lists)."""
        values = dict(values)
        values['topics'] = split_names(values['topics'])
        values['custom_data'] = tuple(_parse_custom_data(values['custom_data']).items())
        values['parameters_of'] = split_names(values['parameters_of'])
        return cls(**values)


#: The recorder's parameters: all read-only (they fix the bag at start-up).
RECORD_PARAMS = (
    ParamSpec('output', '', "bag directory to create; '' = rosbag2_YYYY_MM_DD-HH_MM_SS",
              read_only=True),
    ParamSpec('topics', '', "topics to record, comma separated; '' with regex '' = all",
              read_only=True),
    ParamSpec('regex', '', 'also record topics matching this regular expression (re.search)',
              read_only=True),
    ParamSpec('exclude_regex', '', 'never record topics matching this regular expression',
              read_only=True),
    ParamSpec('duration_s', 0.0, 'stop after this long, s (0 = until SIGINT/SIGTERM)',
              minimum=0.0, maximum=1e7, read_only=True),
    ParamSpec('drain_period_s', 0.01, 'period of the pass that takes all waiting messages, s',
              minimum=0.001, maximum=0.5, read_only=True),
    ParamSpec('discovery_period_s', 0.25, 'period of the search for new topics, s',
              minimum=0.05, maximum=60.0, read_only=True),
    ParamSpec('flush_period_s', 0.5, 'longest time data waits in memory before the file, s '
              '(what a crash can lose)', minimum=0.05, maximum=60.0, read_only=True),
    ParamSpec('queue_depth', 500, 'keep-last depth of each subscription, messages',
              minimum=1, maximum=100000, read_only=True),
    ParamSpec('compression', 'zstd', 'MCAP chunk compression', choices=('zstd', 'none'),
              read_only=True),
    ParamSpec('custom_data', '', 'metadata.yaml custom_data, comma separated key=value',
              read_only=True),
    ParamSpec('parameters_of', '/reference', 'nodes whose parameters are copied into '
              'custom_data when they appear, comma separated', read_only=True),
    ParamSpec('graph_only', False, "record the dualpam graph of the recorder's namespace "
              'only (its topics, its nodes\' /parameter_events and /rosout, its reference '
              'parameters), in place of topics, regex and parameters_of', read_only=True),
)
