"""Which topics the recorder records, and of the domain topics which messages (pure)."""
from dualpam_drivers.bags.record_options import RecordOptions
from dualpam_drivers.bags.topic_selection import TopicSelection

TOPICS = ('/joint_states', '/pam_a/kp', '/pam_b/kp', '/rosout', '/parameter_events',
          '/_hidden/x', '/pam_a/_private', '/arm1/joint_states', '/arm1/pam_a/kp',
          '/arm10/joint_states', '/arm2/joint_states', '/diagnostics', '/pam_a/x/y',
          '/daq_driver/arming_state')


def _wanted(selection):
    return {t for t in TOPICS if selection.wants(t)}


def test_without_list_or_regex_every_topic_but_the_hidden_ones():
    assert _wanted(TopicSelection()) == set(TOPICS) - {'/_hidden/x', '/pam_a/_private'}


def test_a_list_with_relative_names_taken_from_the_root():
    assert _wanted(TopicSelection(('joint_states', '/pam_b/kp', '/_hidden/x'))) == {
        '/joint_states', '/pam_b/kp', '/_hidden/x'}     # listed: hidden or not


def test_a_regex_searches_and_adds_to_the_list():
    assert _wanted(TopicSelection(regex='/kp$')) == {'/pam_a/kp', '/pam_b/kp', '/arm1/pam_a/kp'}
    assert _wanted(TopicSelection(('/rosout',), regex='^/pam_a/k')) == {'/rosout', '/pam_a/kp'}


def test_the_exclusion_wins_over_list_and_regex():
    assert _wanted(TopicSelection(exclude_regex='^/(pam_|arm)')) == {
        '/joint_states', '/rosout', '/parameter_events', '/diagnostics',
        '/daq_driver/arming_state'}
    assert _wanted(TopicSelection(('/pam_a/kp', '/rosout'), regex='kp',
                                  exclude_regex='pam_a')) == {'/rosout', '/pam_b/kp'}


def test_graph_only_in_a_namespace_takes_its_graph_and_the_domain_topics():
    options = RecordOptions(topics=('/joint_states',), regex='.', graph_only=True)
    selection = TopicSelection.of(options, '/arm1')
    assert _wanted(selection) == {'/arm1/joint_states', '/arm1/pam_a/kp', '/rosout',
                                  '/parameter_events'}
    assert selection.graph_ns == '/arm1'


def test_graph_only_in_the_root_takes_the_root_graph_only():
    selection = TopicSelection.of(RecordOptions(graph_only=True, exclude_regex='^/diag'), '/')
    assert _wanted(selection) == {'/joint_states', '/pam_a/kp', '/pam_b/kp', '/rosout',
                                  '/parameter_events', '/daq_driver/arming_state',
                                  '/pam_a/_private'}     # a regex selects hidden ones too


def test_without_graph_only_the_options_select_and_the_namespace_is_ignored():
    selection = TopicSelection.of(RecordOptions(topics=('pam_a/kp',), regex='^/arm2/'), '/arm1')
    assert _wanted(selection) == {'/pam_a/kp', '/arm2/joint_states'}
    assert selection.graph_ns is None
    assert not selection.filters_sources('/rosout')
    assert selection.keeps_source('/arm2/daq_driver')


def test_of_the_domain_topics_a_graph_keeps_its_own_nodes_entries():
    selection = TopicSelection.of(RecordOptions(graph_only=True), '/arm1')
    assert [selection.filters_sources(t) for t in
            ('/rosout', '/parameter_events', '/arm1/joint_states', '/arm1/rosout')] == [
        True, True, False, False]
    assert [selection.keeps_source(n) for n in
            ('/arm1/daq_driver', '/arm1/pam_b/position_loop', '/arm2/daq_driver', '/daq_driver',
             '/arm1/other/node', '/arm10/daq_driver')] == [True, True, False, False, False,
                                                            False]
