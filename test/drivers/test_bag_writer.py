"""BagWriter: bags that independent readers (rosbags, mcap + mcap_ros2) read back exactly."""
import io
import os
import shutil
import struct
import subprocess
import sys
import textwrap
import zlib

import numpy as np
import pytest
import yaml
from mcap.reader import NonSeekingReader, SeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from dualpam_drivers.bags import definitions as msg_definitions
from dualpam_drivers.bags.reader import BagError, open_bag, recover_bag
from dualpam_drivers.bags.writer import BagWriter, qos_profile

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000_123_456_789
N = 300
SHARE = os.path.join(sys.prefix, 'share')


class FakeClock:
    """Monotonic clock the test advances by hand."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def _types(name):
    return TYPESTORE.types[name]


def joint_state_cdr(i):
    JointState, Header, Time = (_types('sensor_msgs/msg/JointState'),
                                _types('std_msgs/msg/Header'),
                                _types('builtin_interfaces/msg/Time'))
    msg = JointState(header=Header(stamp=Time(sec=i, nanosec=7 * i), frame_id='plate'),
                     name=['bend'], position=np.array([0.001 * i]),
                     velocity=np.array([], dtype=np.float64), effort=np.array([], dtype=np.float64))
    return TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def float64_cdr(i):
    return TYPESTORE.serialize_cdr(_types('std_msgs/msg/Float64')(data=i * 0.25),
                                   'std_msgs/msg/Float64')


def pressure_cdr(i):
    FluidPressure, Header, Time = (_types('sensor_msgs/msg/FluidPressure'),
                                   _types('std_msgs/msg/Header'),
                                   _types('builtin_interfaces/msg/Time'))
    msg = FluidPressure(header=Header(stamp=Time(sec=0, nanosec=i), frame_id=''),
                        fluid_pressure=101325.0 + i, variance=0.0)
    return TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/FluidPressure')


BEST_EFFORT = qos_profile(reliability='best_effort', depth=0)


def write_sample_bag(path, clock=None, close=True):
    """Three topics, N messages each at 2 ms, log times T0 + 2 ms * i (+1 ns, +2 ns)."""
    writer = BagWriter(path, clock=clock or FakeClock(), custom_data={'run': 'test'})
    js = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState',
                          offered_qos_profiles=[BEST_EFFORT])
    f = writer.add_topic('/pam_a/kp', 'std_msgs/Float64')
    p = writer.add_topic('/pam_a/pressure', 'sensor_msgs/msg/FluidPressure',
                         offered_qos_profiles=[qos_profile(), qos_profile()])
    for i in range(N):
        t = T0 + 2_000_000 * i
        writer.write(js, joint_state_cdr(i), t, t - 1000, sequence=i)
        writer.write(f, float64_cdr(i), t + 1)
        writer.write(p, pressure_cdr(i), t + 2)
    if close:
        writer.close()
    return writer


@pytest.fixture(scope='module')
def sample_bag(tmp_path_factory):
    path = str(tmp_path_factory.mktemp('bags') / 'sample')
    write_sample_bag(path)
    return path


def test_rosbags_reads_types_counts_and_values(sample_bag):
    with Reader(sample_bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        values = {t: [] for t in types}
        for conn, timestamp, raw in reader.messages():
            msg = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
            values[conn.topic].append((timestamp, msg))
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert types == {'/joint_states': 'sensor_msgs/msg/JointState',
                     '/pam_a/kp': 'std_msgs/msg/Float64',
                     '/pam_a/pressure': 'sensor_msgs/msg/FluidPressure'}
    assert counts == {t: N for t in types}
    js = values['/joint_states']
    assert [t for t, _ in js] == [T0 + 2_000_000 * i for i in range(N)]
    assert [m.position[0] for _, m in js] == [0.001 * i for i in range(N)]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in js] == [
        (i, 7 * i) for i in range(N)]
    assert [m.data for _, m in values['/pam_a/kp']] == [i * 0.25 for i in range(N)]
    assert [m.fluid_pressure for _, m in values['/pam_a/pressure']] == [
        101325.0 + i for i in range(N)]
    assert qos['/joint_states'][0].reliability.name == 'BEST_EFFORT'
    assert len(qos['/pam_a/pressure']) == 2 and qos['/pam_a/kp'] == []


def test_mcap_ros2_decodes_values_and_rosbag2_layout(sample_bag):
    with open(os.path.join(sample_bag, 'sample_0.mcap'), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        decoded = {}
        for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=True):
            decoded.setdefault(channel.topic, []).append((message.log_time, message.publish_time,
                                                          message.sequence, msg))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    assert summary.statistics.message_count == 3 * N
    assert {ci.compression for ci in summary.chunk_indexes} == {'zstd'}
    js = decoded['/joint_states']
    assert [m.position[0] for *_, m in js] == [0.001 * i for i in range(N)]
    assert [(lt - pt, seq) for lt, pt, seq, _ in js] == [(1000, i) for i in range(N)]
    kp = decoded['/pam_a/kp']
    assert [lt == pt for lt, pt, _, _ in kp] == [True] * N  # publish time defaults to log time
    for channel in summary.channels.values():
        type_name = summary.schemas[channel.schema_id].name
        assert channel.metadata['topic_type_hash'] == msg_definitions.type_hash(type_name)
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
    qos = {c.topic: yaml.safe_load(c.metadata['offered_qos_profiles'])
           for c in summary.channels.values()}
    assert qos['/joint_states'] == [BEST_EFFORT]
    assert qos['/pam_a/kp'] == []
    # The rosbag2 record carries the same metadata as metadata.yaml (without the top key).
    with open(os.path.join(sample_bag, 'metadata.yaml'), encoding='utf-8') as f:
        on_disk = yaml.safe_load(f)['rosbag2_bagfile_information']
    assert yaml.safe_load(metadata['rosbag2']['serialized_metadata']) == on_disk


def test_non_seeking_reader_validates_whole_file(sample_bag):
    with open(os.path.join(sample_bag, 'sample_0.mcap'), 'rb') as f:
        n = sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages())
    assert n == 3 * N


def test_metadata_yaml_is_rosbag2_version_9(sample_bag):
    with open(os.path.join(sample_bag, 'metadata.yaml'), encoding='utf-8') as f:
        info = yaml.safe_load(f)['rosbag2_bagfile_information']
    last = T0 + 2_000_000 * (N - 1) + 2
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['relative_file_paths'] == ['sample_0.mcap']
    assert info['message_count'] == 3 * N
    assert info['starting_time'] == {'nanoseconds_since_epoch': T0}
    assert info['duration'] == {'nanoseconds': last - T0}
    assert info['files'] == [{'path': 'sample_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': T0},
                              'duration': {'nanoseconds': last - T0}, 'message_count': 3 * N}]
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['custom_data'] == {'run': 'test'}
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/pam_a/kp']['message_count'] == N
    meta = topics['/joint_states']['topic_metadata']
    assert meta['type'] == 'sensor_msgs/msg/JointState'
    assert meta['serialization_format'] == 'cdr'
    assert meta['offered_qos_profiles'] == [BEST_EFFORT]
    assert meta['type_description_hash'] == msg_definitions.type_hash('sensor_msgs/msg/JointState')


def _read_text(*parts):
    with open(os.path.join(SHARE, *parts), encoding='utf-8') as f:
        return f.read()


def test_definition_has_dependencies_in_rosbag2_layout():
    sep = '\n' + '=' * 80 + '\n'
    expected = (_read_text('sensor_msgs', 'msg', 'JointState.msg')
                + sep + 'MSG: std_msgs/Header\n' + _read_text('std_msgs', 'msg', 'Header.msg')
                + sep + 'MSG: builtin_interfaces/Time\n'
                + _read_text('builtin_interfaces', 'msg', 'Time.msg'))
    assert msg_definitions.message_definition('sensor_msgs/msg/JointState') == expected
    # A type without dependencies is just its file.
    assert msg_definitions.message_definition('std_msgs/Float64') == _read_text(
        'std_msgs', 'msg', 'Float64.msg')
    # Each dependency appears once even when reached twice (DiagnosticArray -> Header, status).
    text = msg_definitions.message_definition('diagnostic_msgs/msg/DiagnosticArray')
    assert text.count('MSG: ') == 4
    assert [line for line in text.splitlines() if line.startswith('MSG: ')] == [
        'MSG: diagnostic_msgs/DiagnosticStatus', 'MSG: diagnostic_msgs/KeyValue',
        'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']


def test_unknown_type_is_a_clear_error(tmp_path):
    with pytest.raises(msg_definitions.DefinitionNotFound, match='no_such_msgs/msg/Thing'):
        msg_definitions.message_definition('no_such_msgs/msg/Thing')
    with pytest.raises(msg_definitions.DefinitionNotFound, match='not a ROS message type'):
        msg_definitions.type_hash('JointState')


def test_killed_writer_leaves_readable_bag_missing_only_the_open_chunk(tmp_path):
    """Copying the files mid-run is what a SIGKILL leaves: every flushed chunk is readable."""
    clock = FakeClock()
    writer = BagWriter(tmp_path / 'live', clock=clock, flush_period_s=0.5)
    ch = writer.add_topic('/pam_a/kp', 'std_msgs/msg/Float64')
    for i in range(1000):   # 500 Hz for 2 s of fake time
        clock.now = i * 0.002
        writer.write(ch, float64_cdr(i), T0 + 2_000_000 * i)
    shutil.copytree(tmp_path / 'live', tmp_path / 'killed')
    writer.close()
    with Reader(tmp_path / 'killed') as reader:
        got = [TYPESTORE.deserialize_cdr(raw, c.msgtype).data for c, _, raw in reader.messages()]
        count = reader.message_count
    assert count == len(got)
    assert got == [i * 0.25 for i in range(len(got))]
    # Chunks close every 0.5 s of clock: only the last open chunk (< 0.5 s = 250 msgs) is lost.
    assert 1000 - 250 <= len(got) < 1000
    with open_bag(tmp_path / 'live') as bag:
        assert bag.message_count == 1000


def test_truncated_file_is_refused_then_recovered(tmp_path):
    clock = FakeClock()
    writer = BagWriter(tmp_path / 'bag', clock=clock, chunk_size=4096)
    ch = writer.add_topic('/pam_a/kp', 'std_msgs/msg/Float64')
    for i in range(2000):
        writer.write(ch, float64_cdr(i), T0 + 2_000_000 * i)
    writer.close()
    mcap_path = tmp_path / 'bag' / 'bag_0.mcap'
    cut_size = os.path.getsize(mcap_path) // 2
    os.truncate(mcap_path, cut_size)
    with pytest.raises(BagError, match='truncated MCAP file.*--reindex'):
        open_bag(tmp_path / 'bag')
    done = recover_bag(tmp_path / 'bag')
    kept = done.messages
    assert 500 < kept < 1100 and not done.intact
    assert done.backup == str(tmp_path / 'bag' / 'bag_0.mcap.damaged')
    with Reader(tmp_path / 'bag') as reader:
        got = [TYPESTORE.deserialize_cdr(raw, c.msgtype).data for c, _, raw in reader.messages()]
    assert got == [i * 0.25 for i in range(kept)]
    assert os.path.getsize(done.backup) == cut_size     # the damaged original, as it was
    # the rebuilt bag is intact now: a second recovery changes nothing
    before = {p.name: p.read_bytes() for p in (tmp_path / 'bag').iterdir()}
    again = recover_bag(tmp_path / 'bag')
    assert again.intact and again.messages == kept and again.backup is None
    assert {p.name: p.read_bytes() for p in (tmp_path / 'bag').iterdir()} == before


def test_topic_added_mid_run_and_empty_topic(tmp_path):
    writer = BagWriter(tmp_path / 'bag', clock=FakeClock())
    a = writer.add_topic('/a', 'std_msgs/msg/Float64')
    writer.write(a, float64_cdr(1), T0)
    writer.flush()
    b = writer.add_topic('/b', 'std_msgs/msg/Float64')
    assert writer.add_topic('/a', 'std_msgs/msg/Float64') == a
    writer.write(b, float64_cdr(2), T0 + 10)
    writer.add_topic('/never', 'sensor_msgs/msg/FluidPressure')
    writer.close()
    with Reader(tmp_path / 'bag') as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        data = [(c.topic, TYPESTORE.deserialize_cdr(raw, c.msgtype).data)
                for c, _, raw in reader.messages()]
    assert counts == {'/a': 1, '/b': 1, '/never': 0}
    assert data == [('/a', 0.25), ('/b', 0.5)]


def test_close_is_idempotent_and_refuses_writes_after(tmp_path):
    writer = BagWriter(tmp_path / 'bag', compression='none')
    ch = writer.add_topic('/a', 'std_msgs/msg/Float64')
    writer.write(ch, float64_cdr(1), T0)
    writer.close()
    writer.close()
    with pytest.raises(ValueError, match='closed'):
        writer.add_topic('/b', 'std_msgs/msg/Float64')
    with open_bag(tmp_path / 'bag') as bag:
        assert bag.message_count == 1
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / 'bag')
    with pytest.raises(ValueError, match='compression'):
        BagWriter(tmp_path / 'other', compression='lzma')


def _check_complete_mcap(data):
    """Check a whole MCAP file by hand from the specification (independent of the writer):
    footer CRC over the summary, every chunk index pointing at its chunk and message index
    records, and the statistics equal to the messages a linear scan finds.  Returns the
    message count."""
    assert data[:8] == data[-8:] == b'\x89MCAP0\r\n'
    footer_at = len(data) - 8 - 29
    opcode, length, summary_start, summary_offset_start, crc = struct.unpack_from(
        '<BQQQI', data, footer_at)
    assert (opcode, length) == (0x02, 20)
    assert zlib.crc32(data[summary_start:footer_at + 25]) == crc
    assert summary_start < summary_offset_start < footer_at
    summary = SeekingReader(io.BytesIO(data)).get_summary()
    for index in summary.chunk_indexes:
        op, body = struct.unpack_from('<BQ', data, index.chunk_start_offset)
        assert op == 0x06 and 9 + body == index.chunk_length
        start, end = struct.unpack_from('<QQ', data, index.chunk_start_offset + 9)
        assert (start, end) == (index.message_start_time, index.message_end_time)
        for channel_id, offset in index.message_index_offsets.items():
            op, _, channel = struct.unpack_from('<BQH', data, offset)
            assert (op, channel) == (0x07, channel_id)
        assert index.chunk_start_offset + index.chunk_length + index.message_index_length == \
            max(index.message_index_offsets.values()) + 9 + struct.unpack_from(
                '<Q', data, max(index.message_index_offsets.values()) + 1)[0]
    scanned = sum(1 for _ in NonSeekingReader(io.BytesIO(data), validate_crcs=True)
                  .iter_messages())
    assert summary.statistics.message_count == scanned
    assert summary.statistics.chunk_count == len(summary.chunk_indexes)
    return scanned


def test_every_chunk_leaves_a_complete_file(tmp_path):
    """After each chunk (closed by age or by size) the file on disk is a whole MCAP file."""
    clock = FakeClock()
    writer = BagWriter(tmp_path / 'bag', clock=clock, flush_period_s=0.5, chunk_size=3000)
    mcap_path = tmp_path / 'bag' / 'bag_0.mcap'
    assert _check_complete_mcap(mcap_path.read_bytes()) == 0   # header and summary only
    js = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    kp = writer.add_topic('/pam_a/kp', 'std_msgs/msg/Float64')
    sizes, counts = [], []
    for i in range(600):
        clock.now = i * 0.002
        writer.write(js, joint_state_cdr(i), T0 + 2_000_000 * i)
        writer.write(kp, float64_cdr(i), T0 + 2_000_000 * i + 1)
        size = os.path.getsize(mcap_path)
        if not sizes or size != sizes[-1]:
            sizes.append(size)
            counts.append(_check_complete_mcap(mcap_path.read_bytes()))
    writer.close()
    counts.append(_check_complete_mcap(mcap_path.read_bytes()))
    # ~100 B per JointState record: chunks close by size (3000 B) long before 0.5 s of clock.
    assert len(counts) > 20
    assert counts == sorted(counts) and counts[-1] == 1200
    assert sizes == sorted(sizes)                # the file only grows


@pytest.mark.slow
def test_bag_is_written_without_rclpy(tmp_path):
    """The bags package is pure: with rclpy and every message package unimportable, a bag is
    written (definitions and hashes from the installed interface files) and read back."""
    payload = bytes(joint_state_cdr(3))
    script = textwrap.dedent(f'''
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                top = name.split('.')[0]
                if top == 'rclpy' or top.endswith('_msgs') or top == 'builtin_interfaces':
                    raise ImportError('blocked: ' + name)
        sys.meta_path.insert(0, Block())
        from dualpam_drivers.bags.reader import open_bag
        from dualpam_drivers.bags.writer import BagWriter
        with BagWriter({str(tmp_path / 'bag')!r}) as writer:
            ch = writer.add_topic('/js', 'sensor_msgs/msg/JointState')
            writer.write(ch, {payload!r}, 5)
        with open_bag({str(tmp_path / 'bag')!r}) as bag:
            print(bag.topics['/js'].message_count, [m.data for m in bag.messages()])
        assert not any(m.split('.')[0] == 'rclpy' for m in sys.modules)
    ''')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f'1 [{payload!r}]'
    with Reader(tmp_path / 'bag') as reader:
        conn, _, raw = next(reader.messages())
        assert TYPESTORE.deserialize_cdr(raw, conn.msgtype).position[0] == 0.003


def test_stale_metadata_is_rewritten_and_the_intact_mcap_kept(tmp_path):
    """A writer killed between the file and metadata.yaml leaves a stale count: --reindex
    rewrites metadata.yaml only (independent check: yaml and rosbags), the MCAP bytes stay."""
    with BagWriter(tmp_path / 'bag') as writer:
        ch = writer.add_topic('/pam_a/kp', 'std_msgs/msg/Float64')
        for i in range(50):
            writer.write(ch, float64_cdr(i), T0 + 2_000_000 * i)
    meta = tmp_path / 'bag' / 'metadata.yaml'
    mcap_bytes = (tmp_path / 'bag' / 'bag_0.mcap').read_bytes()
    info = yaml.safe_load(meta.read_text())
    info['rosbag2_bagfile_information']['message_count'] = 40
    meta.write_text(yaml.safe_dump(info))
    done = recover_bag(tmp_path / 'bag')
    assert (done.messages, done.intact, done.backup) == (50, False, None)
    assert (tmp_path / 'bag' / 'bag_0.mcap').read_bytes() == mcap_bytes
    assert sorted(p.name for p in (tmp_path / 'bag').iterdir()) == ['bag_0.mcap', 'metadata.yaml']
    assert yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']['message_count'] == 50
    with Reader(tmp_path / 'bag') as reader:
        assert reader.message_count == 50


def test_damaged_summary_is_refused(tmp_path):
    """A byte changed in the summary (statistics, chunk index) is caught by the footer's CRC,
    which the mcap library does not check itself."""
    with BagWriter(tmp_path / 'bag') as writer:
        ch = writer.add_topic('/pam_a/kp', 'std_msgs/msg/Float64')
        for i in range(50):
            writer.write(ch, float64_cdr(i), T0 + 2_000_000 * i)
    path = tmp_path / 'bag' / 'bag_0.mcap'
    data = bytearray(path.read_bytes())
    summary_start = struct.unpack('<Q', data[-8 - 20:-8 - 12])[0]
    data[summary_start + 20] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(BagError, match='damaged MCAP summary .CRC mismatch.*--reindex'):
        open_bag(tmp_path / 'bag')
