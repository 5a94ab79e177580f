"""QoS between rclpy and the bags' plain QoS mapping (`dualpam_drivers.bags.writer.qos_profile`).

`qos_to_dict` records a publisher's offered QoS; `subscription_profile` makes the rclpy
profile of the recorder's choice (`dualpam_drivers.bags.qos_choice`).
"""
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dualpam_drivers.bags.qos_choice import SubscriptionQos
from dualpam_drivers.bags.writer import qos_profile

__all__ = ['qos_to_dict', 'subscription_profile']


def _duration_dict(duration: Duration) -> dict[str, int]:
    sec, nsec = divmod(int(duration.nanoseconds), 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def qos_to_dict(profile: QoSProfile) -> dict:
    """An rclpy QoSProfile as the rosbag2 (metadata v9) mapping
    :func:`dualpam_drivers.bags.writer.qos_profile`."""
    return qos_profile(
        history=profile.history.name.lower(), depth=profile.depth,
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline=_duration_dict(profile.deadline), lifespan=_duration_dict(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration=_duration_dict(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def subscription_profile(choice: SubscriptionQos) -> QoSProfile:
    """The keep-last rclpy QoSProfile of `choice`."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=choice.depth,
        reliability=ReliabilityPolicy[choice.reliability.upper()],
        durability=DurabilityPolicy[choice.durability.upper()])
