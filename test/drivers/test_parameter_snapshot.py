"""Which nodes' parameters go into a bag's custom_data, and as what text (pure)."""
from dualpam_drivers.bags.parameter_snapshot import (
    custom_data_entries,
    parameter_text,
    snapshot_nodes,
)
from dualpam_drivers.bags.record_options import RecordOptions


def test_the_nodes_are_parameters_of_or_with_graph_only_the_graphs_reference():
    options = RecordOptions(parameters_of=('reference', '/arm1/other'))
    assert snapshot_nodes(options, '/arm2') == ('/reference', '/arm1/other')
    graph = RecordOptions(parameters_of=('/x',), graph_only=True)
    assert snapshot_nodes(graph, '/arm2') == ('/arm2/reference',)
    assert snapshot_nodes(graph, '/') == ('/reference',)


def test_scalars_as_text_and_nothing_else():
    assert [parameter_text(v) for v in (True, False, 0, -12, 8.0, 2e-05, 0.1, 'sin', '')] == [
        'true', 'false', '0', '-12', '8.0', '2e-05', '0.1', 'sin', '']
    assert [parameter_text(v) for v in (None, [1, 2], [b'\x00'], ['a'])] == [None] * 4


def test_entries_are_node_dot_name_of_the_scalars():
    values = [('period_s', 8.0), ('cycles', 7), ('kind', 'sinusoid'), ('use_sim_time', False),
              ('table', [1.0, 2.0]), ('unset', None)]
    assert custom_data_entries('/arm1/reference', values) == {
        '/arm1/reference.period_s': '8.0', '/arm1/reference.cycles': '7',
        '/arm1/reference.kind': 'sinusoid', '/arm1/reference.use_sim_time': 'false'}
