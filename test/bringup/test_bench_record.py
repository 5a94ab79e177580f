"""The helpers of `dualpam bench record` and `bench graph` (the benchmarks are not tests)."""
import math
import os
import resource
import subprocess
import sys

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from dualpam_bringup.bench import graph as bench_graph
from dualpam_bringup.bench import record as bench_record
from dualpam_drivers.ros import wire

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def test_header_stamp_read_from_cdr_matches_the_deserialiser():
    Header = TYPESTORE.types['std_msgs/msg/Header']
    Time = TYPESTORE.types['builtin_interfaces/msg/Time']
    for sec, nanosec, frame in ((0, 0, ''), (1_797_150_959, 999_999_999, 'plate'), (-3, 5, 'x')):
        header = Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame)
        js = TYPESTORE.types['sensor_msgs/msg/JointState'](
            header=header, name=['a'], position=np.array([1.0]), velocity=np.array([], float),
            effort=np.array([], float))
        fp = TYPESTORE.types['sensor_msgs/msg/FluidPressure'](
            header=header, fluid_pressure=101325.0, variance=0.0)
        for msg, name in ((js, 'sensor_msgs/msg/JointState'),
                          (fp, 'sensor_msgs/msg/FluidPressure')):
            data = TYPESTORE.serialize_cdr(msg, name)
            assert bench_record._header_stamp_ns(data) == sec * 10**9 + nanosec


def test_sequence_gaps_count_missing_numbers():
    gaps = bench_record.sequence_gaps({'/a': np.array([1, 2, 3, 4]), '/b': np.array([5, 6, 9, 10]),
                                       '/c': np.array([3, 1, 2, 2])})
    assert gaps == {'/a': 0, '/b': 2, '/c': 0}


def test_stamp_gaps_count_missing_samples():
    stamps = np.array([0, 2, 4, 10, 12, 20]) * 1_000_000   # ms at 500 Hz: 6, 8 and 14-18 missing
    assert bench_record._stamp_gaps(stamps, 500.0) == 2 + 3


def test_graph_topics_are_the_wire_topics():
    topics = bench_record.graph_topics()
    assert len(topics) == 12
    assert topics[wire.REFERENCE] == ('sensor_msgs/msg/JointState', 1)
    assert topics[wire.side_topic('b', wire.GAIN)] == ('sensor_msgs/msg/JointState', 2)


def test_offline_throughput_runs():
    rate, size = bench_record.offline(n_messages=3000, n_topics=3)
    assert rate > 0 and size > 3000 * 10


@pytest.mark.slow
def test_process_usage_agrees_with_the_kernel_accounting():
    sum(i * i for i in range(300_000))             # some CPU time of this process
    before = os.times()
    cpu_s, rss_mb = bench_graph.process_usage(os.getpid())
    after = os.times()
    assert before.user + before.system - 0.02 <= cpu_s <= after.user + after.system + 0.02
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    assert 10.0 < rss_mb <= peak_mb + 1.0
    child = subprocess.Popen([sys.executable, '-c', 'pass'])
    child.wait()
    assert all(math.isnan(v) for v in bench_graph.process_usage(child.pid))   # gone
