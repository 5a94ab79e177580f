"""The graph's parameters, checked before any node starts (`check_graph_parameters`).

``dualpam sim``, ``dualpam main`` and ``dualpam rig`` load params files (``--params-file``,
the rig file) into every node.  A node refuses a bad value when it starts; by then the main
job's recorder has opened a bag, and in a graph of separate processes the refusal reads as a
dead node.  So the commands first read, for each node of the graph, the values it will be
given, and validate them with that node's own parameter table and config builder
(`NODE_TABLES`, the same `checked_build` the node runs):

- a params file that is not one (missing, not YAML, not a mapping of node names, or one that
  rcl's parser refuses) is named with the reason;
- a refused value is named with its node and the reason (``pam_a/position_loop:
  kp0_kpa_per_deg must be >= 1e-06, got -1.0``);
- a name that no node of the graph declares (a typo, which a node would silently ignore) is
  a warning line: the run goes on with that node's value unchanged.

The values are read as the nodes read them: by rcl's own parser, through bare nodes of the
graph's names and namespaces (wildcards, namespaces and the order of the files resolved as
for the nodes), with the command's overrides (`GraphOptions.node_overrides`) on top.  Each
bare node only declares what it is given; none starts a service, a timer or a subscription.
"""
import re
import sys
from collections.abc import Callable, Mapping, Sequence

import rclpy
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from dualpam_bringup.node_table import GRAPH, graph_name
from dualpam_control.core import position_loop_config, pressure_loop_config, reference_config
from dualpam_drivers.daq import driver_config, rig_config
from dualpam_drivers.errors import CommandError
from dualpam_drivers.parameters import checked_build, defaults
from dualpam_drivers.ros import dds_transport
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_drivers.sampling import graph_membership
from dualpam_drivers.topics import push_namespace
from dualpam_sim.physics import plant_config

__all__ = ['NODE_TABLES', 'RCLPY_PARAMETERS', 'check_graph_parameters', 'check_node_values',
           'check_params_file', 'given_values', 'unknown_names']

#: The graph identity every graph node declares (`dualpam_drivers.ros.graph_identity`).
_GRAPH_TABLE = (graph_membership.SPECS, graph_membership.GraphConfig.from_values)
#: The driver's read-only ``rig.*`` parameters, declared only with ``backend: contec``.
_RIG_TABLE = (rig_config.SPECS, rig_config.RigConfig.from_values)
#: Each graph executable's parameter tables: ``exe -> ((specs, build), ...)``, as its node
#: declares them (`dualpam_drivers.ros.params.ValidatedParameters`).
NODE_TABLES = {
    'plant': ((plant_config.SPECS, plant_config.PlantConfig.from_values), _GRAPH_TABLE),
    'daq_driver': ((driver_config.SPECS, driver_config.DriverConfig.from_values),
                   _GRAPH_TABLE, _RIG_TABLE),
    'reference': ((reference_config.SPECS, reference_config.ReferenceConfig.from_values),
                  _GRAPH_TABLE),
    'position_loop': ((position_loop_config.SPECS,
                       position_loop_config.PositionLoopConfig.from_values), _GRAPH_TABLE),
    'pressure_loop': ((pressure_loop_config.SPECS,
                       pressure_loop_config.PressureLoopConfig.from_values), _GRAPH_TABLE),
}
#: Parameters every rclpy node declares itself, and the prefix of rclpy's QoS overrides.
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')
_QOS_OVERRIDES = 'qos_overrides.'
#: rcl's reason in an `RCLInvalidROSArgsError`, without the source locations after it.
_RCL_REASON = re.compile(r'Error: (.*?)(?:, at /|$)')


def _tables(exe: str, values: Mapping) -> tuple:
    tables = NODE_TABLES[exe]
    if exe == 'daq_driver' and values.get('backend') != 'contec':
        return tuple(t for t in tables if t is not _RIG_TABLE)
    return tables


def _declared(exe: str) -> set:
    return {spec.name for specs, _ in NODE_TABLES[exe] for spec in specs}


def check_node_values(exe: str, given: Mapping) -> dict:
    """The values node `exe` runs with: its defaults, then `given` (``{name: value}`` as rcl
    typed them; an integer for a float parameter counts as that float, as the node takes it),
    checked as the node checks them.  Names it does not declare are left out.

    Raises
    ------
    ValueError
        With the first reason the node would refuse them for.
    """
    values = {}
    for specs, build in _tables(exe, given):
        table = defaults(specs)
        for spec in specs:
            if spec.name in given:
                value = given[spec.name]
                table[spec.name] = float(value) if spec.kind is float and type(value) is int \
                    else value
        checked_build(specs, build, table)
        values.update(table)
    return values


def unknown_names(given: Mapping[str, Mapping], graph: Sequence = GRAPH,
                  overrides: Sequence[str] = ()) -> dict:
    """``{name: [node, ...]}``: the names given to nodes of `graph` (``given`` maps each
    `graph_name` to its ``{name: value}``) that no node of the graph declares, nor rclpy;
    `overrides` (the command's own) are left out."""
    known = set(RCLPY_PARAMETERS).union(overrides, *(_declared(exe) for exe, _ in graph))
    out = {}
    for exe, ns in graph:
        for name in given[graph_name(exe, ns)]:
            if name not in known and not name.startswith(_QOS_OVERRIDES):
                out.setdefault(name, []).append(graph_name(exe, ns))
    return out


def check_params_file(path: str) -> None:
    """Refuse a params file that cannot be read, is not YAML, or holds something other than a
    mapping of node names to blocks (`CommandError`; an empty file, which rcl takes, is
    accepted).  rcl's own structure checks follow in `given_values`."""
    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f)
    except OSError as exc:
        raise CommandError(f'cannot read the params file {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        where = getattr(exc, 'problem_mark', None)
        line = f' (line {where.line + 1})' if where is not None else ''
        raise CommandError(f'the params file {path} is not YAML: '
                           f'{getattr(exc, "problem", None) or exc}{line}') from None
    if doc is not None and not isinstance(doc, dict):
        raise CommandError(f'the params file {path} is not a ROS 2 params file: it holds a '
                           f'{type(doc).__name__}, not a mapping of node names to '
                           'ros__parameters blocks')


def _bare_node(context, exe: str, ns: str, files: Sequence[str],
               overrides: Sequence[tuple]) -> Node:
    cli = ['--ros-args']
    for f in files:
        cli += ['--params-file', f]
    given = [Parameter(n, value=v) for n, v in overrides]
    given.append(Parameter('start_type_description_service', value=False))
    return Node(exe, namespace=ns, context=context, cli_args=cli, parameter_overrides=given,
                automatically_declare_parameters_from_overrides=True,
                start_parameter_services=False, enable_rosout=False)


def given_values(files: Sequence[str], graph: Sequence = GRAPH,
                 overrides_of: Callable[[str], Sequence[tuple]] | None = None,
                 namespace: str = '/') -> dict:
    """``{graph_name: {name: value}}``: what each node of `graph` is given by the params
    `files` (in order, as rcl resolves them for its name and namespace, pushed into the
    graph's `namespace`) and by ``overrides_of(exe)`` (``[(name, value)]``, on top).

    Raises
    ------
    CommandError
        Naming the first file that is not a params file, with rcl's reason.
    """
    for path in files:
        check_params_file(path)
    context = rclpy.Context()
    dds_transport.select()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    try:
        for path in files:
            try:
                nodes.append(_bare_node(context, 'dualpam_params_check', '/', [path], ()))
            except RuntimeError as exc:      # rcl's RCLInvalidROSArgsError
                match = _RCL_REASON.search(str(exc))
                reason = match.group(1) if match else str(exc)
                raise CommandError(f'the params file {path} is not a ROS 2 params file: '
                                   f'{reason}') from None
        out = {}
        for exe, ns in graph:
            node = _bare_node(context, exe, push_namespace(namespace, ns), files,
                              overrides_of(exe) if overrides_of is not None else ())
            nodes.append(node)
            out[graph_name(exe, ns)] = {
                name: p.value for name, p in node.get_parameters_by_prefix('').items()}
        return out
    finally:
        destroy_nodes(nodes)
        rclpy.try_shutdown(context=context)


def check_graph_parameters(options, graph: Sequence = GRAPH, prog: str = 'dualpam sim') -> dict:
    """Check what every node of `graph` will be given under `options`
    (`bringup.GraphOptions`: its params files and overrides) before any node starts.

    Prints one warning line per name that no node declares; returns
    ``{graph_name: values}``, each node's checked values (`check_node_values`).

    Raises
    ------
    CommandError
        For a file that is not a params file, or a value a node would refuse (the node named).
    """
    given = given_values(options.files(), graph, options.node_overrides, options.namespace)
    values = {}
    for exe, ns in graph:
        name = graph_name(exe, ns)
        try:
            values[name] = check_node_values(exe, given[name])
        except (TypeError, ValueError) as exc:
            raise CommandError(f'{name}: {exc}') from None
    ours = {n for exe, _ in graph for n, _ in options.node_overrides(exe)}
    for name, nodes in unknown_names(given, graph, sorted(ours)).items():
        print(f'{prog}: warning: {name} (given to {", ".join(nodes)}) is not a parameter of '
              'any node of the graph: ignored', file=sys.stderr, flush=True)
    return values
