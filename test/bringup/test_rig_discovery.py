"""Who can reach the rig: discovery stays on this machine unless the user chose a range, and
the registry's ROS 2 has no DDS security (doc/rig.md, "Who can reach the rig")."""
import sys
from pathlib import Path

import pytest

from dualpam_drivers.ros import dds_transport


def test_no_range_chosen_becomes_localhost_and_says_so():
    env = {'ROS_DOMAIN_ID': '3'}
    line = dds_transport.localhost_unless_chosen(env)
    assert env == {'ROS_DOMAIN_ID': '3', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    assert line.startswith('discovery range LOCALHOST, this machine only (the default here')


@pytest.mark.parametrize('env, line', [
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'},
     'discovery range SUBNET (ROS_AUTOMATIC_DISCOVERY_RANGE)'),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'},
     'discovery range OFF (ROS_AUTOMATIC_DISCOVERY_RANGE)'),
    ({'ROS_LOCALHOST_ONLY': '1'}, 'discovery range LOCALHOST (ROS_LOCALHOST_ONLY=1)'),
])
def test_a_range_the_user_chose_is_kept_and_named(env, line):
    before = dict(env)
    assert dds_transport.localhost_unless_chosen(env) == line
    assert env == before


def test_after_the_udp_profile_was_selected_it_still_reads_as_localhost(tmp_path, monkeypatch):
    monkeypatch.setenv('TMPDIR', str(tmp_path))
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    dds_transport.select(env)
    assert dds_transport.localhost_unless_chosen(env) == \
        "discovery range LOCALHOST (over UDP: dualpam's Fast DDS profile)"


def test_the_pinned_fast_dds_is_built_without_dds_security():
    """The evidence doc/rig.md gives; should a new pin have security, this fails and the
    paragraph (and an SROS2 test) is due."""
    config = Path(sys.prefix) / 'include' / 'fastrtps' / 'config.h'
    text = config.read_text(encoding='utf-8')
    assert '#define HAVE_SECURITY 0' in text
    library = next((Path(sys.prefix) / 'lib').glob('libfastrtps.so.2.*'))
    assert b'builtin.PKI-DH' not in library.read_bytes()
