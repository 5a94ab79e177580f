"""The graph identity policy (pure): which messages a node takes, and the adoption of the
driver's announcement."""
import re

import pytest

from dualpam_drivers.parameters import checked_build
from dualpam_drivers.sampling.graph_membership import (
    SPECS,
    Admission,
    GraphConfig,
    GraphMembership,
    check_graph_id,
    draw_graph_id,
)


def test_a_given_identity_admits_its_own_messages_and_drops_every_other():
    m = GraphMembership('g1')
    assert m.known and m.identity == 'g1'
    assert m.admit('g1') is Admission.OURS
    assert [m.admit(f) for f in ('g2', '', 'g2', 'G1')] == [
        Admission.FIRST_FOREIGN, Admission.FOREIGN, Admission.FOREIGN, Admission.FOREIGN]
    assert m.foreign == 4 and m.foreign_ids == {'g2', '', 'G1'}
    assert m.admit('g1') is Admission.OURS and m.foreign == 4


def test_without_an_identity_every_message_waits_until_the_first_announcement():
    m = GraphMembership()
    assert not m.known
    assert m.admit('g1') is Admission.WAITING and m.admit('') is Admission.WAITING
    assert m.foreign == 0                            # waiting is not foreign
    assert m.adopt('g1') is Admission.OURS and m.identity == 'g1'
    assert m.adopt('g1') is Admission.OURS           # the same driver again
    assert m.adopt('g2') is Admission.FIRST_FOREIGN  # a second driver: not adopted
    assert m.identity == 'g1' and m.admit('g2') is Admission.FOREIGN and m.foreign == 2


def test_an_invalid_announcement_is_not_adopted():
    m = GraphMembership()
    assert m.adopt('') is Admission.WAITING and m.adopt('a b') is Admission.WAITING
    assert not m.known


def test_a_flood_of_identities_keeps_a_bounded_record():
    m = GraphMembership('g1')
    for i in range(1000):
        m.admit(f'x{i}')
    assert m.foreign == 1000 and len(m.foreign_ids) == 8


def test_drawn_identities_are_valid_and_differ():
    ids = {draw_graph_id() for _ in range(100)}
    assert len(ids) == 100
    assert all(re.fullmatch(r'[0-9a-f]{16}', i) and check_graph_id(i) == i for i in ids)


@pytest.mark.parametrize('bad', ['a b', 'x' * 65, 'g/1', 'g.1', 'ä'])
def test_the_parameter_refuses_what_is_not_an_identity(bad):
    with pytest.raises(ValueError, match='graph_id must be 1-64 of'):
        checked_build(SPECS, GraphConfig.from_values, {'graph_id': bad})


def test_the_parameter_is_read_only_and_empty_means_learn_it():
    (spec,) = SPECS
    assert spec.name == 'graph_id' and spec.read_only and spec.default == ''
    assert checked_build(SPECS, GraphConfig.from_values, {'graph_id': ''}) == GraphConfig('')
    assert GraphConfig.from_values({'graph_id': 'replay-0a'}).graph_id == 'replay-0a'
