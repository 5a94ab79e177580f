"""The recorder's subscription QoS from its publishers' offers (pure)."""
from dualpam_drivers.bags.qos_choice import SubscriptionQos, subscription_qos
from dualpam_drivers.bags.writer import qos_profile

RELIABLE = qos_profile(reliability='reliable', durability='volatile')
BEST_EFFORT = qos_profile(reliability='best_effort', durability='volatile')
LATCHED = qos_profile(reliability='reliable', durability='transient_local')


def test_reliable_and_latched_only_when_every_publisher_is():
    assert subscription_qos([RELIABLE, RELIABLE], 500) == SubscriptionQos(
        500, 'reliable', 'volatile')
    assert subscription_qos([RELIABLE, BEST_EFFORT], 500) == SubscriptionQos(
        500, 'best_effort', 'volatile')
    assert subscription_qos([LATCHED], 1) == SubscriptionQos(1, 'reliable', 'transient_local')
    assert subscription_qos([LATCHED, RELIABLE], 10) == SubscriptionQos(
        10, 'reliable', 'volatile')


def test_an_unknown_policy_counts_as_not_reliable_nor_latched():
    odd = qos_profile(reliability='system_default', durability='unknown')
    assert subscription_qos([LATCHED, odd], 5) == SubscriptionQos(5, 'best_effort', 'volatile')


def test_no_offer_gives_best_effort_volatile():
    assert subscription_qos([], 3) == SubscriptionQos(3, 'best_effort', 'volatile')
