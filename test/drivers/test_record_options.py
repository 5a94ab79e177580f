"""The recorder's options from and to its parameters, and their validation (pure)."""
import time

import pytest

from dualpam_drivers.bags.record_options import RECORD_PARAMS, RecordOptions, default_bag_name
from dualpam_drivers.parameters import defaults


def test_the_parameter_defaults_build_the_default_options():
    assert RecordOptions.from_parameters(defaults(RECORD_PARAMS)) == RecordOptions()


def test_lists_are_comma_or_blank_separated_and_names_made_absolute():
    values = {**defaults(RECORD_PARAMS), 'topics': '/a, b,,c', 'parameters_of': 'reference /x',
              'custom_data': 'run=3, who=me,empty='}
    options = RecordOptions.from_parameters(values)
    assert options.topics == ('/a', 'b', 'c')
    assert options.parameters_of == ('/reference', '/x')
    assert options.custom_data == (('run', '3'), ('who', 'me'), ('empty', ''))


def test_parameter_values_are_the_inverse_of_from_parameters():
    options = RecordOptions(output='runs/x', topics=('/a', '/b'), regex='^/p', duration_s=2.5,
                            queue_depth=7, compression='none', custom_data={'k': 'v', 'n': '1'},
                            parameters_of=('/arm1/reference',), graph_only=True)
    values = options.parameter_values()
    assert list(values) == [spec.name for spec in RECORD_PARAMS]
    assert (values['topics'], values['custom_data'], values['parameters_of']) == (
        '/a,/b', 'k=v,n=1', '/arm1/reference')
    assert RecordOptions.from_parameters(values) == options


@pytest.mark.parametrize('changes, match', [
    ({'regex': '('}, 'regex is not a valid'),
    ({'exclude_regex': '[a'}, 'exclude_regex is not a valid'),
    ({'drain_period_s': 0.0}, 'drain_period_s must be >= 0.001'),
    ({'queue_depth': 0}, 'queue_depth must be >= 1'),
    ({'compression': 'lz4'}, 'compression must be one of'),
    ({'graph_only': 1}, 'graph_only must be of type bool'),
])
def test_invalid_options_are_refused_with_the_reason(changes, match):
    with pytest.raises(ValueError, match=match):
        RecordOptions(**changes)


def test_a_custom_data_item_without_key_or_value_sign_is_refused():
    for item in ('novalue', '=3'):
        with pytest.raises(ValueError, match=f"key=value, got '{item}'"):
            RecordOptions.from_parameters({**defaults(RECORD_PARAMS), 'custom_data': item})


def test_the_default_bag_name_is_rosbag2s_in_local_time():
    now = time.mktime((2024, 3, 5, 7, 8, 9, 0, 0, -1))
    assert default_bag_name(now) == 'rosbag2_2024_03_05-07_08_09'
