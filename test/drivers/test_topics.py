"""Graph namespaces (pure): a graph's topics, nodes and clock under ``--namespace``."""
import re

import pytest

from dualpam_drivers import topics


@pytest.mark.parametrize('text, ns', [('', '/'), ('/', '/'), ('arm1', '/arm1'),
                                      ('/arm1', '/arm1'), ('/lab/arm_2/', '/lab/arm_2'),
                                      ('lab/arm2', '/lab/arm2')])
def test_a_namespace_is_made_absolute(text, ns):
    assert topics.check_namespace(text) == ns


@pytest.mark.parametrize('bad', ['1arm', 'arm 1', 'arm-1', 'lab//arm', '~arm', 'arm/~'])
def test_what_is_not_a_ros_namespace_is_refused_with_the_rule(bad):
    with pytest.raises(ValueError, match="letters, digits and '_'"):
        topics.check_namespace(bad)


def test_topics_nodes_and_clock_of_a_namespaced_graph():
    assert topics.in_graph('/', topics.JOINT_STATES) == '/joint_states'
    assert topics.in_graph('/arm1', topics.JOINT_STATES) == '/arm1/joint_states'
    assert topics.in_graph('/arm1', topics.side_topic('a', topics.PRESSURE)) == \
        '/arm1/pam_a/pressure'
    assert topics.in_graph('/arm1', topics.DRIVER_GRAPH_ID) == '/arm1/daq_driver/graph_id'
    assert [topics.push_namespace(g, n) for g, n in (
        ('/', '/'), ('/', '/pam_a'), ('/arm1', '/'), ('/arm1', '/pam_a'))] == [
        '/', '/pam_a', '/arm1', '/arm1/pam_a']
    assert topics.clock_remap('/') == ()
    assert topics.clock_remap('/arm1') == ('-r', '/clock:=/arm1/clock')


def test_a_node_finds_its_graph_from_its_own_namespace():
    assert topics.graph_namespace('/') == '/'
    assert topics.graph_namespace('/arm1') == '/arm1'
    assert topics.graph_namespace('/pam_a', per_pam=True) == '/'
    assert topics.graph_namespace('/lab/arm1/pam_b', per_pam=True) == '/lab/arm1'


GRAPH_TOPICS = ['/plant/analog_inputs', '/plant/analog_outputs', '/joint_states', '/reference',
                '/pam_a/pressure', '/pam_b/valve_command', '/pam_a/kp', '/diagnostics', '/clock',
                '/daq_driver/graph_id', '/daq_driver/arming_state']


def test_the_recorders_selection_holds_its_graph_and_nothing_beside_it():
    root = re.compile(topics.graph_topics_regex('/'))
    arm1 = re.compile(topics.graph_topics_regex('/arm1'))
    for topic in GRAPH_TOPICS:
        assert root.search(topic), topic
        assert arm1.search('/arm1' + topic) and not arm1.search(topic), topic
        assert not root.search('/arm1' + topic), topic
    for selection in (root, arm1):                   # the domain's, filtered by node
        assert selection.search('/parameter_events') and selection.search('/rosout')
        assert not selection.search('/tf')
    assert not arm1.search('/arm10/joint_states') and not arm1.search('/arm1')


def test_which_nodes_are_of_a_graph():
    for node in ('/daq_driver', '/plant', '/pam_a/position_loop', '/pam_b/pressure_loop',
                 '/recorder'):
        assert topics.node_in_graph(node, '/') and not topics.node_in_graph(node, '/arm1')
        assert topics.node_in_graph('/arm1' + node, '/arm1')
        assert not topics.node_in_graph('/arm1' + node, '/')
        assert not topics.node_in_graph('/arm10' + node, '/arm1')
    assert not topics.node_in_graph('/lab/other', '/')
    assert not topics.node_in_graph('/arm1/pam_c/x', '/arm1')
