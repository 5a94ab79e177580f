"""The DDS transport of dualpam's node processes: UDP, never shared memory.

Why (measured; doc/graph.md, "A peer's death never stalls the driver"): Fast DDS's
shared-memory transport guards each process's receive port with an interprocess mutex in the
shared segment.  A process SIGKILLed while one of its threads holds that mutex (it takes it
for every message it receives) leaves it locked.  Every process that then sends to it waits
for the mutex, up to 1 s per attempt (Fast DDS builds boost.interprocess with a 1000 ms lock
timeout), inside ``publish()``: rmw_fastrtps publishes synchronously, in the caller's thread,
and a participant's sends are serialised, so none of them gets through meanwhile.  That is
how the driver stalled for 1-3 s when a position loop (which reads ``/joint_states``) was
killed.  A UDP datagram to a dead process is simply dropped.

So every node process turns shared memory off (`select`, before rclpy creates its
participant), keeping the discovery range it was given:

- ``ROS_AUTOMATIC_DISCOVERY_RANGE`` unset or ``SUBNET``: Fast DDS's builtin transports are set
  to UDPv4 only (``FASTDDS_BUILTIN_TRANSPORTS``);
- ``LOCALHOST`` (or the deprecated ``ROS_LOCALHOST_ONLY=1``): rmw_fastrtps adds a
  shared-memory transport to that range whatever the environment says, so the process uses
  ``SYSTEM_DEFAULT`` instead, with a Fast DDS profile (`LOCALHOST_PROFILE`, written to a file
  of the temporary directory) that does what the LOCALHOST range does, over UDP alone:
  unicast discovery through 127.0.0.1, traffic on the loopback interface only.  Such a
  process and one of rmw's own LOCALHOST range see each other as usual;
- anything else is the user's choice and is left alone: ``FASTDDS_BUILTIN_TRANSPORTS`` or a
  profile file (``FASTRTPS_DEFAULT_PROFILES_FILE``) already set, the ranges ``OFF`` and
  ``SYSTEM_DEFAULT``, static peers (``ROS_STATIC_PEERS``) with LOCALHOST, another RMW.
"""
import os
import tempfile
from collections.abc import MutableMapping

__all__ = ['LOCALHOST_PROFILE', 'TRANSPORT', 'USER_CHOICES', 'localhost_unless_chosen',
           'profile_path', 'select']

#: Fast DDS's builtin transports of a node process (``FASTDDS_BUILTIN_TRANSPORTS``).
TRANSPORT = 'UDPv4'
#: Variables by which a user has already chosen the transports: left alone.
USER_CHOICES = ('FASTDDS_BUILTIN_TRANSPORTS', 'FASTRTPS_DEFAULT_PROFILES_FILE')
#: The LOCALHOST discovery range over UDP alone, as the default Fast DDS participant profile:
#: the loopback interface only, no multicast, 127.0.0.1 as the initial peer for up to 32
#: participants (the unicast ports of participant ids 0-31).
LOCALHOST_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- dualpam: the LOCALHOST discovery range over UDP alone (dualpam_drivers/ros/dds_transport.py) -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>dualpam_udp_localhost</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="dualpam_udp_localhost" is_default_profile="true">
    <rtps>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
      <userTransports><transport_id>dualpam_udp_localhost</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""  # noqa: E501 (the XML comment above is part of the profile text)
_RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
_LOCALHOST_ONLY = 'ROS_LOCALHOST_ONLY'


def profile_path() -> str:
    """Where `select` writes `LOCALHOST_PROFILE`: a file of this user's in the temporary
    directory."""
    return os.path.join(tempfile.gettempdir(), f'dualpam-fastdds-udp-localhost-{os.getuid()}.xml')


def _write_profile(path):
    """Write `LOCALHOST_PROFILE` to `path` atomically (a concurrent reader sees a whole file)."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix='.dualpam-fastdds-')
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as f:
            f.write(LOCALHOST_PROFILE)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def select(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Turn Fast DDS's shared memory off in `environ` (default: this process's environment) as
    the module docstring says; call it before ``rclpy.init``.

    Returns what it did (``'UDPv4'``, or ``'LOCALHOST over UDPv4'`` with the profile written),
    or None when it left the environment alone.
    """
    env = os.environ if environ is None else environ
    rmw = env.get('RMW_IMPLEMENTATION', '')
    if any(name in env for name in USER_CHOICES) or rmw not in ('', 'rmw_fastrtps_cpp'):
        return None
    localhost_only = env.get(_LOCALHOST_ONLY, '') == '1'
    discovery_range = 'LOCALHOST' if localhost_only else env.get(_RANGE, '')
    if discovery_range in ('', 'SUBNET'):
        env['FASTDDS_BUILTIN_TRANSPORTS'] = TRANSPORT
        return TRANSPORT
    if discovery_range != 'LOCALHOST' or env.get('ROS_STATIC_PEERS', ''):
        return None
    path = profile_path()
    _write_profile(path)
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = path
    env[_RANGE] = 'SYSTEM_DEFAULT'
    env.pop(_LOCALHOST_ONLY, None)
    return f'LOCALHOST over {TRANSPORT}'


def localhost_unless_chosen(environ: MutableMapping[str, str] | None = None) -> str:
    """Keep discovery on this machine unless the user chose a range: set
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in `environ` (default: this process's, which
    the node processes inherit) when neither it nor ``ROS_LOCALHOST_ONLY`` is set.  Call it
    before `select`.  Returns the line that says which range is in force, and why."""
    env = os.environ if environ is None else environ
    if env.get(_LOCALHOST_ONLY, '') == '1':
        return 'discovery range LOCALHOST (ROS_LOCALHOST_ONLY=1)'
    chosen = env.get(_RANGE, '')
    if chosen == 'SYSTEM_DEFAULT' and env.get('FASTRTPS_DEFAULT_PROFILES_FILE') == profile_path():
        return 'discovery range LOCALHOST (over UDP: dualpam\'s Fast DDS profile)'   # `select`'s
    if chosen:
        return f'discovery range {chosen} (ROS_AUTOMATIC_DISCOVERY_RANGE)'
    env[_RANGE] = 'LOCALHOST'
    return ('discovery range LOCALHOST, this machine only (the default here; set '
            'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET to reach the lab network)')
