"""Which nodes' parameters the recorder copies into the bag's ``custom_data``, and how (pure).

The nodes are ``parameters_of`` (default ``/reference``); with ``graph_only`` the reference
node of the recorder's graph instead (``/arm1/reference`` for the graph in ``/arm1``).  Each is
asked once, when it appears in the graph; ``/parameter_events`` (recorded) then carries the
changes.  Every scalar parameter becomes the entry ``<node>.<name>`` (``/reference.period_s``)
with its value as text: ``true``/``false``, an integer in decimal, a float as Python's
``repr`` (``8.0``, ``2e-05``: it reads back exactly), a string as it is.  Arrays and unset
parameters are left out.  Asking the nodes' parameter services is
`dualpam_drivers.ros.parameter_snapshot`.
"""
from collections.abc import Iterable

from dualpam_drivers.bags.record_options import RecordOptions
from dualpam_drivers.topics import push_namespace

__all__ = ['custom_data_entries', 'parameter_text', 'snapshot_nodes']


def snapshot_nodes(options: RecordOptions, namespace: str) -> tuple[str, ...]:
    """Full names of the nodes whose parameters a recorder in `namespace` copies."""
    if options.graph_only:
        return (push_namespace(namespace, '/reference'),)
    return options.parameters_of


def parameter_text(value: object) -> str | None:
    """A parameter's value (bool, int, float or str; anything else: None) as text."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return value
    return None


def custom_data_entries(node: str, values: Iterable[tuple[str, object]]) -> dict[str, str]:
    """The ``custom_data`` entries of the parameters ``(name, value)`` of node `node`."""
    entries = {}
    for name, value in values:
        text = parameter_text(value)
        if text is not None:
            entries[f'{node}.{name}'] = text
    return entries
