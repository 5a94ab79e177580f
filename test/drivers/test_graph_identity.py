"""A running graph takes messages of its own only: a foreign publisher's samples, angles and
valve commands never reach a loop or the driver; nodes given no identity adopt the driver's;
the player refuses a live graph's topics and replays as foreign everywhere else."""
import numpy as np
import pytest
import rclpy
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import FluidPressure, JointState

from dualpam_bringup.graph.in_process import run_in_process
from dualpam_bringup.sim_bringup import GraphOptions
from dualpam_drivers.bags.writer import BagWriter, qos_profile
from dualpam_drivers.errors import CommandError
from dualpam_drivers.nodes.daq_driver import DaqDriverNode
from dualpam_drivers.nodes.player import REPLAY_PREFIX, PlayOptions, play
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.teardown import destroy_nodes

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
INTRUDER = 'intruder'
WARNING = 'dropped a message of another graph on '
PERIOD_NS = 2_000_000                                # 500 Hz


class Intruder(rclpy.node.Node):
    """Answers every sample of the graph with messages of another identity on every sampled
    topic, stamped with the next sample's time (so they come before the graph's own): wild
    angles, pressures, references and valve commands."""

    def __init__(self, **kwargs):
        super().__init__('intruder', **kwargs)
        qos = wire.sample_pub_qos(True)
        self.pubs = [(self.create_publisher(JointState, topic, qos), names, values)
                     for topic, names, values in (
                         (wire.JOINT_STATES, ('bend',), (1.5,)),
                         (wire.REFERENCE, ('bend',), (-1.0,)),
                         (wire.ANALOG_INPUTS, wire.AI_CHANNELS, (9.0, 9.0, 9.0)),
                         (wire.ANALOG_OUTPUTS, wire.AO_CHANNELS, (10.0, 10.0)),
                         (wire.side_topic('a', wire.VALVE_COMMAND), ('valve_a',), (10.0,)),
                         (wire.side_topic('b', wire.VALVE_COMMAND), ('valve_b',), (0.0,)))]
        self.pressures = [self.create_publisher(FluidPressure, wire.side_topic(s, t), qos)
                          for s in wire.SIDES for t in (wire.PRESSURE, wire.PRESSURE_REFERENCE)]
        self.sent = 0
        self.create_subscription(JointState, wire.JOINT_STATES, self._on_sample,
                                 wire.sample_sub_qos(True))

    def _on_sample(self, msg):
        if msg.header.frame_id == INTRUDER:
            return
        stamp = wire.stamp_ns(msg.header) + PERIOD_NS
        for pub, names, values in self.pubs:
            pub.publish(wire.joint_state(stamp, names, values, frame_id=INTRUDER))
        for pub in self.pressures:
            pub.publish(wire.fluid_pressure(stamp, 900e3, frame_id=INTRUDER))
        self.sent += 1


def _same(a, b):
    return np.array_equal(a, b, equal_nan=True)


@pytest.mark.slow
def test_a_foreign_publisher_reaches_no_loop_and_no_driver(capfd):
    quiet, quiet_info = run_in_process(GraphOptions(lockstep=True, duration_s=1.0, seed=3))
    capfd.readouterr()
    intruders = []

    def intruder(ctx):
        intruders.append(Intruder(context=ctx))
        return intruders[0]
    hit, info = run_in_process(GraphOptions(lockstep=True, duration_s=1.0, seed=3),
                               extra_nodes=[intruder])
    err = capfd.readouterr().err
    assert intruders[0].sent >= 400                  # it answered most samples
    assert len(hit.stamp_ns) == len(quiet.stamp_ns) == 500
    for field in ('theta_deg', 'theta_d_deg', 'p_kpa', 'p_ref_kpa', 'valve_v', 'ao_v',
                  'kp_amplification'):
        assert _same(getattr(hit, field), getattr(quiet, field)), field
    # every node that reads a sampled topic dropped and counted them, and said so once
    for node in ('/plant', '/daq_driver', '/reference', '/pam_a/position_loop',
                 '/pam_b/position_loop', '/pam_a/pressure_loop', '/pam_b/pressure_loop'):
        assert info['faults'][node].get('foreign_message', 0) >= 400, node
        assert 'foreign_message' not in quiet_info['faults'][node]
    lines = [line for line in err.splitlines() if WARNING in line]
    assert len(lines) == 7, lines
    assert all(f"(graph_id '{INTRUDER}', ours '" in line for line in lines)
    assert info['driver']['answered'] == quiet_info['driver']['answered']


def test_nodes_given_no_identity_adopt_the_drivers():
    adopted = {}

    def look(nodes, _extra):
        adopted.update({n.get_fully_qualified_name(): n.graph.id for n in nodes})
    record, info = run_in_process(GraphOptions(lockstep=True, duration_s=0.5, graph_id=''),
                                  on_progress=look)
    (drawn,) = set(adopted.values())
    assert len(drawn) == 16 and int(drawn, 16) >= 0
    assert len(adopted) == 7 and len(record.stamp_ns) == 250
    assert np.isfinite(record.valve_v).all()


@pytest.fixture
def bag(tmp_path):
    """A bag of the graph in /live: 50 angles of a dead graph's identity, 2 ms apart."""
    path = str(tmp_path / 'bag')
    JointStateT = TYPESTORE.types['sensor_msgs/msg/JointState']
    Header = TYPESTORE.types['std_msgs/msg/Header']
    Time = TYPESTORE.types['builtin_interfaces/msg/Time']
    with BagWriter(path) as writer:
        js = writer.add_topic('/live/joint_states', 'sensor_msgs/msg/JointState',
                              offered_qos_profiles=[qos_profile(reliability='reliable')])
        for i in range(50):
            msg = JointStateT(header=Header(stamp=Time(sec=0, nanosec=i), frame_id='old'),
                              name=['bend'], position=np.array([float(i)]),
                              velocity=np.array([], float), effort=np.array([], float))
            writer.write(js, TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState'),
                         1_000_000_000 + 2_000_000 * i)
    return path


@pytest.mark.slow
def test_the_player_refuses_a_live_graphs_topics_and_replays_as_foreign_elsewhere(context, bag):
    driver = DaqDriverNode(context=context, namespace='/live')
    probe = rclpy.create_node('probe', context=context)
    got = []
    probe.create_subscription(JointState, '/replay/live/joint_states', got.append, 100)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    try:
        with pytest.raises(CommandError) as refused:
            play(PlayOptions(bag=bag, delay_s=0.0), context=context)
        assert str(refused.value).endswith(
            'namespace /live is taken by a running graph (its driver /live/daq_driver); a '
            'replay of /live/joint_states on /live/joint_states there would answer its '
            'samples: stop it, or play into a namespace of its own (--ros-args -r '
            '__ns:=/replay) or remap the topic (-r FROM:=TO) or domain (ROS_DOMAIN_ID=N)')
        remapped = play(PlayOptions(bag=bag, delay_s=0.0), context=context,
                        cli_args=['--ros-args', '-r', '/live/joint_states:=/elsewhere/js'])
        assert remapped == {'/live/joint_states': 50}
        played = play(PlayOptions(bag=bag, delay_s=0.5), context=context, namespace='/replay')
        assert played == {'/live/joint_states': 50}
        for _ in range(100):
            executor.spin_once(timeout_sec=0.02)
            if len(got) == 50:
                break
        assert [m.position[0] for m in got] == [float(i) for i in range(50)]
        (frame,) = {m.header.frame_id for m in got}
        assert frame.startswith(REPLAY_PREFIX) and len(frame) == len(REPLAY_PREFIX) + 16
    finally:
        executor.shutdown()
        driver.close()
        destroy_nodes([driver, probe])
