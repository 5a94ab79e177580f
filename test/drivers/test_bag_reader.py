"""The bag reader: reads bags other writers made; everything else is one clear BagError."""
import numpy as np
import pytest
from mcap.writer import Writer as McapWriter
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from dualpam_drivers.bags.reader import BagError, open_bag
from dualpam_drivers.bags.writer import BagWriter
from dualpam_drivers.errors import CommandError
from dualpam_drivers.ros.bag_messages import decoded, message_class

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def test_reads_a_bag_written_by_rosbags(tmp_path):
    """rosbags' own rosbag2 MCAP writer is an independent producer of the format."""
    path = tmp_path / 'rosbags_bag'
    Float64 = TYPESTORE.types['std_msgs/msg/Float64']
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/kp', 'std_msgs/msg/Float64', typestore=TYPESTORE)
        for i in range(25):
            writer.write(conn, 1_000 + i, TYPESTORE.serialize_cdr(Float64(data=i / 4),
                                                                  'std_msgs/msg/Float64'))
    with open_bag(path) as bag:
        assert bag.topics['/kp'].type == 'std_msgs/msg/Float64'
        assert bag.topics['/kp'].message_count == 25
        assert [(t, m.data) for t, m in decoded(bag, '/kp')] == [
            (1_000 + i, i / 4) for i in range(25)]
        assert bag.start_ns == 1_000 and bag.end_ns == 1_024


def test_reads_an_mcap_file_directly_and_custom_data(tmp_path):
    payload = TYPESTORE.serialize_cdr(TYPESTORE.types['std_msgs/msg/Float64'](data=2.0),
                                      'std_msgs/msg/Float64')
    with BagWriter(tmp_path / 'bag', custom_data={'experiment': 'paper'}) as writer:
        ch = writer.add_topic('/kp', 'std_msgs/msg/Float64')
        writer.write(ch, payload, 5, 3)
    with open_bag(tmp_path / 'bag' / 'bag_0.mcap') as bag:
        assert bag.custom_data == {'experiment': 'paper'}
        assert [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in bag.messages()] == [
            ('/kp', 5, 3, payload)]
        assert bag.definition('/kp').endswith('\nfloat64 data\n')
        with pytest.raises(BagError, match="no topic '/nope' in the bag"):
            decoded(bag, '/nope')


def test_foreign_mcap_profile_is_refused(tmp_path):
    path = tmp_path / 'foreign.mcap'
    with open(path, 'wb') as f:
        writer = McapWriter(f)
        writer.start(profile='', library='test')
        schema = writer.register_schema('x', 'jsonschema', b'{}')
        channel = writer.register_channel('/x', 'json', schema)
        writer.add_message(channel, 1, b'{}', 1)
        writer.finish()
    with pytest.raises(BagError, match="foreign MCAP profile ''"):
        open_bag(path)


@pytest.mark.parametrize('content, match', [
    (b'', 'bad magic'),
    (b'not an mcap file at all', 'bad magic'),
    (b'\x89MCAP0\r\n' + bytes(64) + b'\x89MCAP0\r\n', 'not a readable MCAP file'),
])
def test_garbage_files_are_refused(tmp_path, content, match):
    path = tmp_path / 'x.mcap'
    path.write_bytes(content)
    with pytest.raises(BagError, match=match):
        open_bag(path)


def test_bad_paths_and_metadata(tmp_path):
    with pytest.raises(CommandError, match='no such bag'):   # a command fails with it as it is
        open_bag(tmp_path / 'missing')
    with pytest.raises(BagError, match='not a bag'):
        open_bag(tmp_path)
    (tmp_path / 'notes.txt').write_text('x')
    with pytest.raises(BagError, match='not a bag'):
        open_bag(tmp_path / 'notes.txt')
    bad = tmp_path / 'bad'
    bad.mkdir()
    (bad / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed')
    with pytest.raises(BagError, match='malformed rosbag2 metadata'):
        open_bag(bad)
    (bad / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  storage_identifier: mcap\n'
        '  relative_file_paths: [gone_0.mcap]\n')
    with pytest.raises(BagError, match='gone_0.mcap, which is missing'):
        open_bag(bad)


def test_message_class():
    from sensor_msgs.msg import JointState
    assert message_class('sensor_msgs/msg/JointState') is JointState
    with pytest.raises(BagError, match='not installed'):
        message_class('no_such_msgs/msg/X')
    with pytest.raises(BagError, match='not a message type'):
        message_class('JointState')


def test_undecodable_message_is_a_bag_error(tmp_path):
    with BagWriter(tmp_path / 'bag') as writer:
        ch = writer.add_topic('/js', 'sensor_msgs/msg/JointState')
        writer.write(ch, b'\x00\x01\x00\x00' + np.arange(3, dtype=np.uint8).tobytes(), 5)
    with open_bag(tmp_path / 'bag') as bag:
        with pytest.raises(BagError, match="does not deserialize as sensor_msgs/msg/JointState"):
            decoded(bag, '/js')
