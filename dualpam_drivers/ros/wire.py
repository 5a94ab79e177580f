"""What travels between dualpam's nodes: topic names, QoS, stamps and message constructors.

Units on the wire are SI (REP 103): angles in rad, pressures in Pa absolute
(`sensor_msgs/FluidPressure`), volts for analog channels and valve commands, stamps in integer
nanoseconds.  The control core works in deg and kPa gauge; nodes convert at their boundary with
`dualpam_drivers.units`.

Stamped named values (analog channels, valve commands, K_P) travel as `sensor_msgs/JointState`
with the channel name in ``name`` and the value in ``position``: JointState is the standard
stamped message with named float64 entries, so 16-bit quantised volts pass exactly and
generic tools (rqt_plot, Foxglove, the recorder) read them without custom interfaces.

The names themselves live in the pure `dualpam_drivers.topics` (re-exported here, so nodes
write ``wire.JOINT_STATES``); this module adds what needs rclpy.

QoS (REP 2003): sampled signals are published reliable, keep-last 100 in real time and 2000
(4 s at 500 Hz) in lockstep, where a recorder that falls behind a graph faster than real time
must still get every sample (`sample_pub_qos`);
subscribers use the sensor-data profile (best effort, keep-last 5) in real time, so a late
message is dropped rather than queued, and reliable keep-last 10 in lockstep, where a lost
sample would stall the graph.  No publish waits for a peer: a keep-last writer drops its
oldest unacknowledged sample rather than block on a reader that stopped or died, and node
processes send over UDP, never shared memory (`dualpam_drivers.ros.dds_transport`).
"""
import math
from collections.abc import Iterable, Sequence

from builtin_interfaces.msg import Time
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Header

from dualpam_drivers.topics import (
    AI_CHANNELS,
    ANALOG_INPUTS,
    ANALOG_OUTPUTS,
    AO_CHANNELS,
    CLOCK,
    DRIVER_ARMING_STATE,
    GAIN,
    GAIN_NAMES,
    JOINT_STATES,
    PRESSURE,
    PRESSURE_REFERENCE,
    REFERENCE,
    SIDES,
    VALVE_COMMAND,
    namespace,
    side_topic,
)

#: The topic and channel names (from `dualpam_drivers.topics`), QoS, stamps and messages.
__all__ = ['AI_CHANNELS', 'ANALOG_INPUTS', 'ANALOG_OUTPUTS', 'AO_CHANNELS', 'ARMING_QOS', 'CLOCK',
           'DRIVER_ARMING_STATE', 'GAIN', 'GAIN_NAMES', 'JOINT_STATES', 'PRESSURE',
           'PRESSURE_REFERENCE', 'REFERENCE', 'SIDES', 'VALVE_COMMAND', 'namespace', 'side_topic',
           'SAMPLE_PUB_QOS', 'sample_pub_qos', 'sample_sub_qos', 'stamp_ns', 'set_stamp',
           'set_time', 'joint_state', 'fluid_pressure', 'first_position', 'JointStateRing',
           'FluidPressureRing']


# --- QoS --------------------------------------------------------------------------------------
#: Publishers of sampled signals: reliable as REP 2003's system default, but keep-last 100
#: (200 ms at 500 Hz) instead of 10, so a reliable subscriber such as the recorder that is
#: descheduled for a while catches up instead of losing the overwritten samples.
SAMPLE_PUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
_LOCKSTEP_PUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
_LOCKSTEP_SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)


#: The driver's arming state: latched (transient local), the newest state only.
ARMING_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def sample_pub_qos(lockstep: bool) -> QoSProfile:
    """Publisher QoS of sampled signals: reliable keep-last 100 in real time, 2000 in lockstep."""
    return _LOCKSTEP_PUB_QOS if lockstep else SAMPLE_PUB_QOS


def sample_sub_qos(lockstep: bool) -> QoSProfile:
    """Subscription QoS of sampled signals: sensor data in real time, reliable in lockstep."""
    return _LOCKSTEP_SUB_QOS if lockstep else qos_profile_sensor_data


# --- stamps -----------------------------------------------------------------------------------
def stamp_ns(header: Header) -> int:
    """Integer nanoseconds of a `std_msgs/Header` stamp."""
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def set_stamp(header: Header, ns: int) -> None:
    """Write integer nanoseconds `ns` (>= 0) into a header's stamp."""
    set_time(header.stamp, ns)


def set_time(time_msg: Time, ns: int) -> None:
    """Write integer nanoseconds `ns` (>= 0) into a `builtin_interfaces/Time`."""
    time_msg.sec, time_msg.nanosec = divmod(int(ns), 1_000_000_000)


# --- messages ---------------------------------------------------------------------------------
def joint_state(stamp: int, names: Sequence[str], values: Iterable[float],
                frame_id: str = '') -> JointState:
    """A JointState stamped `stamp` (ns) with `names` and float `values` in ``position``;
    `frame_id` is the graph identity (`dualpam_drivers.sampling.graph_membership`)."""
    msg = JointState()
    set_stamp(msg.header, stamp)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


class JointStateRing:
    """`count` preallocated JointStates with fixed `names`, refilled in turn (per-sample answers).

    Building a JointState (its header, three arrays and the setters' checks) costs about 4 us
    of CPU, refilling one of these about 0.7 us; a node that answers every sample refills.  A
    message handed out stays unchanged for the next ``count - 1`` calls of `fill`, so a node
    may keep the newest ``count - 1`` answers (to repeat them, or to hold one back) while it
    builds the next.  ``publish()`` serialises at once, so refilling after it is safe.

    Parameters
    ----------
    names : sequence of str
        The ``name`` entries, one per value.
    count : int
        Messages in the ring, >= 2.
    """

    def __init__(self, names: Sequence[str], count: int = 2) -> None:
        if count < 2:
            raise ValueError(f'count must be >= 2, got {count!r}')
        self._msgs = [JointState(name=list(names), position=[0.0] * len(names))
                      for _ in range(count)]
        self._n = len(names)
        self._i = 0

    @property
    def messages(self) -> list[JointState]:
        """The ring's messages (to give them a ``header.frame_id``)."""
        return list(self._msgs)

    def fill(self, stamp: int, values: Sequence[float]) -> JointState:
        """The next message, stamped `stamp` (ns) with `values` (floats, one per name)."""
        if len(values) != self._n:
            raise ValueError(f'expected {self._n} values, got {len(values)}')
        msg = self._msgs[self._i]
        self._i = (self._i + 1) % len(self._msgs)
        set_time(msg.header.stamp, stamp)
        position = msg.position          # array('d'): written in place, no setter checks
        for i, v in enumerate(values):
            position[i] = v
        return msg


class FluidPressureRing:
    """`count` preallocated FluidPressures, refilled in turn, as `JointStateRing` (the same
    rule: a message handed out stays unchanged for the next ``count - 1`` calls of `fill`)."""

    def __init__(self, count: int = 2) -> None:
        if count < 2:
            raise ValueError(f'count must be >= 2, got {count!r}')
        self._msgs = [FluidPressure() for _ in range(count)]
        self._i = 0

    @property
    def messages(self) -> list[FluidPressure]:
        """The ring's messages (to give them a ``header.frame_id``)."""
        return list(self._msgs)

    def fill(self, stamp: int, p_pa_abs: float) -> FluidPressure:
        """The next message, stamped `stamp` (ns), `p_pa_abs` in Pa absolute (variance 0)."""
        msg = self._msgs[self._i]
        self._i = (self._i + 1) % len(self._msgs)
        set_time(msg.header.stamp, stamp)
        msg.fluid_pressure = float(p_pa_abs)
        return msg


def fluid_pressure(stamp: int, p_pa_abs: float, frame_id: str = '') -> FluidPressure:
    """A FluidPressure stamped `stamp` (ns), `p_pa_abs` in Pa absolute (variance 0: unknown);
    `frame_id` is the graph identity."""
    msg = FluidPressure()
    set_stamp(msg.header, stamp)
    msg.header.frame_id = frame_id
    msg.fluid_pressure = float(p_pa_abs)
    return msg


def first_position(msg: JointState) -> float:
    """``position[0]`` of a JointState, or NaN when it is empty (a malformed message)."""
    return msg.position[0] if len(msg.position) else math.nan
