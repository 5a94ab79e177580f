"""`wire.JointStateRing` and `wire.FluidPressureRing`: preallocated per-sample messages that a
node refills in turn instead of building a new one for every answer."""
import pytest

from dualpam_drivers.ros import wire


def test_joint_state_ring_fills_in_turn_and_keeps_the_previous_answers():
    ring = wire.JointStateRing(('valve_a',), count=3)
    first = ring.fill(1_500_000_123, (4.25,))
    assert wire.stamp_ns(first.header) == 1_500_000_123
    assert list(first.name) == ['valve_a'] and list(first.position) == [4.25]
    second, third = ring.fill(2, (5.0,)), ring.fill(3, (6.0,))
    assert len({id(first), id(second), id(third)}) == 3
    assert list(first.position) == [4.25] and wire.stamp_ns(first.header) == 1_500_000_123
    assert ring.fill(4, (7.0,)) is first                   # the oldest is refilled
    assert list(first.position) == [7.0] and wire.stamp_ns(first.header) == 4
    assert list(second.position) == [5.0]


def test_joint_state_ring_refuses_the_wrong_number_of_values_and_changes_nothing():
    ring = wire.JointStateRing(('a', 'b'))
    msg = ring.fill(7, (1.0, 2.0))
    with pytest.raises(ValueError, match='expected 2 values'):
        ring.fill(8, (1.0,))
    assert ring.fill(9, (3.0, 4.0)) is not msg             # the failed fill took no slot
    assert list(msg.position) == [1.0, 2.0]
    with pytest.raises(ValueError, match='count must be >= 2'):
        wire.JointStateRing(('a',), count=1)


def test_fluid_pressure_ring_matches_the_one_off_message():
    ring = wire.FluidPressureRing()
    for m in ring.messages:                  # what a node's GraphIdentity does to them
        m.header.frame_id = 'g1'
    msg = ring.fill(123, 250_000.5)
    ref = wire.fluid_pressure(123, 250_000.5, 'g1')
    assert msg == ref
    assert ring.fill(124, 1.0) is not msg and ring.fill(125, 2.0) is msg
    assert msg.fluid_pressure == 2.0 and msg.header.frame_id == 'g1'


def test_a_rings_messages_are_the_ones_it_fills():
    ring = wire.JointStateRing(('bend',), count=3)
    filled = {id(ring.fill(k, (0.0,))) for k in range(3)}
    assert filled == {id(m) for m in ring.messages}
    assert wire.joint_state(5, ('bend',), (1.0,), frame_id='g1').header.frame_id == 'g1'
