"""The names the node graph shares: topics, the two sides, channel and gain names (pure).

The absolute names below are those of a graph in the root namespace.  A graph may run under a
namespace of its own (``dualpam sim --namespace arm1``: every node pushed into ``/arm1``), so
that several actuators share one DDS domain: its topics are then `in_graph` of it
(``/arm1/joint_states``, ``/arm1/pam_a/pressure``, ``/arm1/diagnostics``, ``/arm1/clock``).
A node finds its graph's namespace from its own (`graph_namespace`: the per-PAM loops sit one
level below it, in ``pam_a`` and ``pam_b``).

`dualpam_drivers.ros.wire` adds QoS and message constructors; pure code (node configs, tools)
takes the names from here without rclpy.
"""
import re

__all__ = ['AI_CHANNELS', 'ANALOG_INPUTS', 'ANALOG_OUTPUTS', 'AO_CHANNELS', 'ARMING_STATE',
           'CLOCK', 'DIAGNOSTICS', 'DRIVER_ARMING_STATE', 'DRIVER_GRAPH_ID', 'GAIN', 'GAIN_NAMES',
           'GRAPH_ID', 'JOINT_STATES', 'PARAMETER_EVENTS', 'PRESSURE', 'PRESSURE_REFERENCE',
           'REFERENCE', 'ROSOUT', 'DOMAIN_TOPICS', 'SIDES', 'VALVE_COMMAND', 'check_namespace',
           'clock_remap', 'graph_namespace', 'graph_topics_regex', 'in_graph', 'namespace',
           'node_in_graph', 'push_namespace', 'side_topic']

#: Simulated DAQ link, plant -> driver: AI volts [angle sensor, pressure sensor A, B].
ANALOG_INPUTS = '/plant/analog_inputs'
#: Simulated DAQ link, driver -> plant: AO volts [valve A, valve B].
ANALOG_OUTPUTS = '/plant/analog_outputs'
#: Measured bending angle, rad (JointState, one joint).
JOINT_STATES = '/joint_states'
#: Reference bending angle theta_d, rad (JointState, one joint), one per sample.
REFERENCE = '/reference'
#: Per-PAM topics, relative to the namespace ``pam_a`` / ``pam_b``.
PRESSURE = 'pressure'                      #: measured pressure, Pa absolute
PRESSURE_REFERENCE = 'pressure_reference'  #: P_d, Pa absolute
VALVE_COMMAND = 'valve_command'            #: valve voltage, V
GAIN = 'kp'                                #: K_P(k) in Pa/rad and K_P(k)/K_P(0)
#: The real rig's arming state (std_msgs/String: disarmed, armed, tripped or estop; latched,
#: transient-local), relative to the DAQ driver (``/daq_driver/arming_state``).
ARMING_STATE = '~/arming_state'
#: The same topic by its absolute name, as the control loops subscribe to it.
DRIVER_ARMING_STATE = '/daq_driver/arming_state'
#: The graph's identity, announced by the DAQ driver (std_msgs/String; latched,
#: transient-local), relative to the driver; `DRIVER_GRAPH_ID` by its absolute name.
GRAPH_ID = '~/graph_id'
DRIVER_GRAPH_ID = '/daq_driver/graph_id'
#: Lockstep simulated time (a namespaced graph's nodes remap ``/clock`` to `in_graph` of it).
CLOCK = '/clock'
#: Every node's 1 Hz diagnostic_msgs/DiagnosticArray.
DIAGNOSTICS = '/diagnostics'
#: rclpy's parameter changes and log lines of every node in the domain (not namespaced).
PARAMETER_EVENTS = '/parameter_events'
ROSOUT = '/rosout'
#: The domain's topics that a graph's recorder keeps its own graph's entries of
#: (`node_in_graph`: each entry names its node).
DOMAIN_TOPICS = (PARAMETER_EVENTS, ROSOUT)

#: The two PAMs: side name -> namespace.
SIDES = ('a', 'b')
AI_CHANNELS = ('angle_sensor', 'pressure_sensor_a', 'pressure_sensor_b')
AO_CHANNELS = ('valve_a', 'valve_b')
GAIN_NAMES = ('kp_pa_per_rad', 'kp_amplification')


def namespace(side: str) -> str:
    """ROS namespace of PAM `side` ('a' or 'b')."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    return f'/pam_{side}'


def side_topic(side: str, name: str) -> str:
    """Absolute name of per-PAM topic `name` for `side`."""
    return f'{namespace(side)}/{name}'


_NAME_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def check_namespace(text: str) -> str:
    """`text` as an absolute graph namespace ('' or '/' -> '/', 'arm1' -> '/arm1'); ValueError
    with the reason when it is not a valid ROS namespace (tokens of letters, digits and '_',
    not starting with a digit, separated by single '/')."""
    if not isinstance(text, str):
        raise ValueError(f'a namespace is a string, got {text!r}')
    body = text.strip('/') if text.startswith('/') or text == '' else text.rstrip('/')
    if body == '':
        return '/'
    for token in body.split('/'):
        if not _NAME_TOKEN.fullmatch(token):
            raise ValueError(f"namespace {text!r} is not a ROS namespace: each part is letters, "
                             "digits and '_', not starting with a digit (e.g. arm1 or lab/arm1)")
    return '/' + body


def in_graph(graph_ns: str, topic: str) -> str:
    """Absolute `topic` (a root-graph name such as `JOINT_STATES`) in the graph of namespace
    `graph_ns` ('/' leaves it as it is)."""
    return topic if graph_ns == '/' else graph_ns + topic


def push_namespace(graph_ns: str, node_ns: str) -> str:
    """The namespace of a node of namespace `node_ns` (relative to the graph: '/', '/pam_a')
    pushed into the graph's `graph_ns` ('/arm1' -> '/arm1', '/arm1/pam_a')."""
    if graph_ns == '/':
        return node_ns
    return graph_ns if node_ns == '/' else graph_ns + node_ns


def clock_remap(graph_ns: str) -> tuple[str, ...]:
    """ROS arguments that give a node of the graph `graph_ns` its graph's lockstep clock
    (rclpy's time source subscribes to ``/clock``); none in the root namespace."""
    return () if graph_ns == '/' else ('-r', f'{CLOCK}:={in_graph(graph_ns, CLOCK)}')


def graph_namespace(node_ns: str, per_pam: bool = False) -> str:
    """The namespace of the graph a node of namespace `node_ns` belongs to: its own, or for a
    per-PAM loop (`per_pam`, namespace ``.../pam_a``) the one above it."""
    if not per_pam:
        return node_ns
    parent = node_ns.rstrip('/').rpartition('/')[0]
    return parent or '/'


def graph_topics_regex(graph_ns: str) -> str:
    """A regular expression (``re.search``) for the topics of the graph of namespace
    `graph_ns`, what its recorder records: the graph's own, none of a graph beside it, and the
    domain's `DOMAIN_TOPICS` (of which it keeps the entries of its graph's nodes)."""
    domain = [re.escape(t) for t in DOMAIN_TOPICS]
    if graph_ns == '/':
        names = (ANALOG_INPUTS, ANALOG_OUTPUTS, JOINT_STATES, REFERENCE, DIAGNOSTICS, CLOCK)
        alternatives = [re.escape(n) for n in names] + [
            re.escape(namespace(s)) + '/[^/]+' for s in SIDES] + ['/daq_driver/[^/]+']
        return '^(' + '|'.join(alternatives + domain) + ')$'
    return '^(' + '|'.join([re.escape(graph_ns) + '/.+'] + domain) + ')$'


def node_in_graph(node: str, graph_ns: str) -> bool:
    """Whether the node of full name `node` (``/arm1/pam_a/position_loop``) belongs to the
    graph of namespace `graph_ns`: in its namespace, or in a per-PAM one below it (the root
    graph: ``/``, ``/pam_a``, ``/pam_b``)."""
    node_ns = node.rpartition('/')[0] or '/'
    if graph_ns == '/':
        return node_ns == '/' or node_ns in {namespace(s) for s in SIDES}
    return node_ns == graph_ns or node_ns in {graph_ns + namespace(s) for s in SIDES}
