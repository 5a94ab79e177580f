"""The player: recorded bytes, on their topics, with the recorded timing (within a tolerance)."""
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from dualpam_drivers.bags.reader import BagError
from dualpam_drivers.bags.writer import BagWriter, qos_profile
from dualpam_drivers.nodes.player import PlayOptions, play, playback_qos
from dualpam_drivers.ros.teardown import destroy_nodes

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000_000_000_000
N_JS = 300


def _log_times():
    """JointState every 2 ms with a 20 ms pause every 100 messages; Float64 every 10 ms."""
    js = []
    t = T0
    for i in range(N_JS):
        js.append(t)
        t += 20_000_000 if i % 100 == 99 else 2_000_000
    f = [T0 + 10_000_000 * i + 1 for i in range((js[-1] - T0) // 10_000_000 + 1)]
    return js, f


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = str(tmp_path_factory.mktemp('play') / 'bag')
    JointStateT = TYPESTORE.types['sensor_msgs/msg/JointState']
    FloatT = TYPESTORE.types['std_msgs/msg/Float64']
    Header = TYPESTORE.types['std_msgs/msg/Header']
    Time = TYPESTORE.types['builtin_interfaces/msg/Time']
    js_times, f_times = _log_times()
    with BagWriter(path) as writer:
        js = writer.add_topic('/play_test/js', 'sensor_msgs/msg/JointState',
                              offered_qos_profiles=[qos_profile(reliability='reliable')])
        f = writer.add_topic('/play_test/f', 'std_msgs/msg/Float64',
                             offered_qos_profiles=[qos_profile(reliability='best_effort')])
        events = [(t, 'js', i) for i, t in enumerate(js_times)] + [
            (t, 'f', i) for i, t in enumerate(f_times)]
        for t, kind, i in sorted(events):
            if kind == 'js':
                msg = JointStateT(header=Header(stamp=Time(sec=0, nanosec=i), frame_id=''),
                                  name=['bend'], position=np.array([float(i)]),
                                  velocity=np.array([], float), effort=np.array([], float))
                writer.write(js, TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState'), t)
            else:
                writer.write(f, TYPESTORE.serialize_cdr(FloatT(data=float(i)),
                                                        'std_msgs/msg/Float64'), t)
    return path


class Capture:
    """Raw subscriptions drained by a thread; keeps middleware receive stamps and bytes."""

    def __init__(self, context, topics):
        self.node = rclpy.create_node('capture', context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.subs = {t: self.node.create_subscription(cls, t, lambda m: None, qos, raw=True)
                     for t, cls in topics.items()}
        self.got = {t: [] for t in topics}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            for topic, sub in self.subs.items():
                with sub.handle:
                    while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                        self.got[topic].append((taken[1]['received_timestamp'], taken[0]))
            time.sleep(0.0005)

    def stop(self):
        time.sleep(0.2)
        self._stop.set()
        self._thread.join()
        destroy_nodes([self.node])


def _values(raws, topic_type):
    return [TYPESTORE.deserialize_cdr(raw, topic_type) for _, raw in raws]


def _timing_errors_ms(received_ns, log_ns, rate):
    """How late each message arrived against the recorded schedule, ms (>= 0).

    The schedule is the recorded log times divided by `rate`, anchored at the earliest arrival
    (so the constant start delay and the transport latency floor are removed).
    """
    offset = np.asarray(received_ns) - (np.asarray(log_ns) - log_ns[0]) / rate
    return (offset - offset.min()) / 1e6


def _assert_recorded_timing(late_ms):
    """The stated tolerance: at least half of the messages within 3 ms of the schedule.

    A player on a loaded machine can be descheduled and publish late for a while (it then
    catches up in a burst, as ros2 bag play does): medians of 0.55 and 1.57 ms were seen on
    the suite's loaded runs. A player that ignores the recorded timing is far off: one that
    skips the bag's 20 ms pauses puts the median at about 20 ms, one that ignores the log
    times altogether at hundreds of ms, and a 1 % drift over the 0.64 s bag at about 3 ms.
    """
    assert np.median(late_ms) < 3.0, (np.median(late_ms), late_ms.max())


@pytest.mark.slow
def test_plays_all_topics_with_recorded_timing(context, bag):
    capture = Capture(context, {'/play_test/js': JointState, '/play_test/f': Float64})
    published = play(PlayOptions(bag=bag, delay_s=1.0), context=context)
    capture.stop()
    js_times, f_times = _log_times()
    assert published == {'/play_test/js': N_JS, '/play_test/f': len(f_times)}
    js = capture.got['/play_test/js']
    assert [m.position[0] for m in _values(js, 'sensor_msgs/msg/JointState')] == [
        float(i) for i in range(N_JS)]
    assert [m.data for m in _values(capture.got['/play_test/f'], 'std_msgs/msg/Float64')] == [
        float(i) for i in range(len(f_times))]
    _assert_recorded_timing(_timing_errors_ms([t for t, _ in js], js_times, 1.0))


def test_rate_offset_filter_and_loop(context, bag):
    capture = Capture(context, {'/play_test/js': JointState, '/play_test/f': Float64})
    js_times, _ = _log_times()
    offset_s = (js_times[100] - T0) / 1e9   # start at message 100
    published = play(PlayOptions(bag=bag, rate=2.0, start_offset_s=offset_s, loop=False,
                                 topics=('/play_test/js',), delay_s=1.0), context=context)
    capture.stop()
    assert published == {'/play_test/js': N_JS - 100}
    assert capture.got['/play_test/f'] == []
    js = capture.got['/play_test/js']
    assert [m.position[0] for m in _values(js, 'sensor_msgs/msg/JointState')] == [
        float(i) for i in range(100, N_JS)]
    _assert_recorded_timing(_timing_errors_ms([t for t, _ in js], js_times[100:], 2.0))
    span_s = (js[-1][0] - js[0][0]) / 1e9
    assert span_s == pytest.approx((js_times[-1] - js_times[100]) / 2e9, abs=0.02)


def test_loop_and_clock(context, bag):
    capture = Capture(context, {'/play_test/js': JointState, '/clock': Clock})
    def stop():   # stop after the second pass started
        return len(capture.got['/play_test/js']) >= N_JS + 10

    published = play(PlayOptions(bag=bag, rate=4.0, loop=True, topics=('/play_test/js',),
                                 clock_hz=100.0, delay_s=1.0), context=context,
                     should_stop=stop)
    capture.stop()
    assert published['/play_test/js'] >= N_JS + 10
    values = [m.position[0] for m in _values(capture.got['/play_test/js'],
                                             'sensor_msgs/msg/JointState')]
    assert values[:N_JS] == [float(i) for i in range(N_JS)]
    assert values[N_JS:N_JS + 10] == [float(i) for i in range(10)]
    clocks = [m.clock.sec * 10**9 + m.clock.nanosec
              for m in _values(capture.got['/clock'], 'rosgraph_msgs/msg/Clock')]
    # /clock carries bag time: from the bag's start, 100 Hz of wall time at rate 4 = 40 ms of
    # bag time per tick.
    assert clocks[0] == T0
    steps = np.diff(clocks[:20])
    assert np.all(steps[steps > 0] == 40_000_000)


def test_bad_options_and_bags_are_refused(context, tmp_path):
    with pytest.raises(ValueError, match='bag is required'):
        PlayOptions()
    with pytest.raises(ValueError, match='rate'):
        PlayOptions(bag='x', rate=0.0)
    with pytest.raises(BagError, match='no such bag'):
        play(PlayOptions(bag=str(tmp_path / 'missing')), context=context)


def test_playback_qos_follows_recorded_offers():
    assert playback_qos([qos_profile(reliability='best_effort')]).reliability == \
        ReliabilityPolicy.BEST_EFFORT
    mixed = [qos_profile(reliability='best_effort'), qos_profile(reliability='reliable')]
    assert playback_qos(mixed).reliability == ReliabilityPolicy.RELIABLE
    assert playback_qos([]).depth == 10
