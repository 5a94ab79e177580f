"""Which discovered topics the recorder records, and which messages of them (pure).

- ``exclude_regex`` (``re.search``) wins: a topic it matches is never recorded;
- else a topic is recorded if it is in ``topics`` (relative names taken from the root, as
  ``joint_states`` for ``/joint_states``) or matches ``regex``;
- with both empty, every topic but the hidden ones (a name part starting with ``_``), as
  ``ros2 bag record -a``;
- ``graph_only`` records the dualpam graph of the recorder's namespace and nothing of a graph
  beside it: its topics (`dualpam_drivers.topics.graph_topics_regex`) in place of ``topics``
  and ``regex``, and of the domain's `dualpam_drivers.topics.DOMAIN_TOPICS`
  (``/parameter_events``, ``/rosout``) the messages of its own nodes only
  (`dualpam_drivers.topics.node_in_graph`).

Every message of any other selected topic is recorded.
"""
import re
from collections.abc import Iterable

from dualpam_drivers.bags.record_options import RecordOptions
from dualpam_drivers.topics import DOMAIN_TOPICS, graph_topics_regex, node_in_graph

__all__ = ['TopicSelection']


def _hidden(name: str) -> bool:
    return any(part.startswith('_') for part in name.split('/') if part)


class TopicSelection:
    """The recorder's choice of topics and of the messages of the domain topics.

    Parameters
    ----------
    topics : iterable of str
        Topics to record.
    regex : str
        Also record topics matching this (``re.search``; '' = none).
    exclude_regex : str
        Never record topics matching this ('' = none).
    graph_ns : str, optional
        The graph whose nodes' messages alone are kept on the domain topics (None: all).
    """

    def __init__(self, topics: Iterable[str] = (), regex: str = '', exclude_regex: str = '',
                 graph_ns: str | None = None) -> None:
        self._listed = frozenset(t if t.startswith('/') else '/' + t for t in topics)
        self._regex = re.compile(regex) if regex else None
        self._exclude = re.compile(exclude_regex) if exclude_regex else None
        self.graph_ns = graph_ns

    @classmethod
    def of(cls, options: RecordOptions, namespace: str) -> 'TopicSelection':
        """The selection of `options` for a recorder in `namespace` (``graph_only`` applied)."""
        if options.graph_only:
            return cls(regex=graph_topics_regex(namespace), exclude_regex=options.exclude_regex,
                       graph_ns=namespace)
        return cls(options.topics, options.regex, options.exclude_regex)

    def wants(self, topic: str) -> bool:
        """Whether absolute topic name `topic` is recorded."""
        if self._exclude is not None and self._exclude.search(topic):
            return False
        if self._listed or self._regex is not None:
            return topic in self._listed or bool(
                self._regex is not None and self._regex.search(topic))
        return not _hidden(topic)

    def filters_sources(self, topic: str) -> bool:
        """Whether messages of `topic` are kept by their source node (`keeps_source`) rather
        than all recorded."""
        return self.graph_ns is not None and topic in DOMAIN_TOPICS

    def keeps_source(self, node: str) -> bool:
        """Whether a domain-topic message from the node of full name `node` is recorded."""
        return self.graph_ns is None or node_in_graph(node, self.graph_ns)
