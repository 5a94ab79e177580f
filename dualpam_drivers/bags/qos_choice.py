"""The QoS of the recorder's subscription to a topic, from its publishers' offers (pure).

rosbag2's adaptation, so that the subscription connects to every publisher: reliable only if
every publisher offers reliable, transient-local (latched messages delivered) only if every
publisher offers transient-local, else best effort and volatile; keep-last ``queue_depth``.
Offers and choice are in the vocabulary of the bag's QoS mapping
(`dualpam_drivers.bags.writer.qos_profile`: ``'reliable'``, ``'best_effort'``,
``'transient_local'``, ``'volatile'``); `dualpam_drivers.ros.bag_qos` converts to and from
rclpy.
"""
import dataclasses
from collections.abc import Mapping, Sequence

__all__ = ['SubscriptionQos', 'subscription_qos']


@dataclasses.dataclass(frozen=True)
class SubscriptionQos:
    """A keep-last subscription QoS.

    Attributes
    ----------
    depth : int
        Keep-last depth, messages.
    reliability : str
        ``'reliable'`` or ``'best_effort'``.
    durability : str
        ``'transient_local'`` or ``'volatile'``.
    """

    depth: int
    reliability: str
    durability: str


def subscription_qos(offered: Sequence[Mapping], depth: int) -> SubscriptionQos:
    """The subscription QoS for publishers offering `offered` (bag QoS mappings), keep-last
    `depth` messages; best effort and volatile when nothing is offered."""
    reliable = bool(offered) and all(q['reliability'] == 'reliable' for q in offered)
    latched = bool(offered) and all(q['durability'] == 'transient_local' for q in offered)
    return SubscriptionQos(depth=depth, reliability='reliable' if reliable else 'best_effort',
                           durability='transient_local' if latched else 'volatile')
