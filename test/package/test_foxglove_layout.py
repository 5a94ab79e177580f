"""The shipped Foxglove layout, config/foxglove/dualpam.json: it parses, every panel it places
is configured and every one configured is placed, and it names the graph's topics only (that
the running graph serves them: test/bringup/test_live_view.py)."""
import json

from dualpam_drivers.foxglove_view import ERROR_CHANNEL
from dualpam_drivers.topics import (
    DIAGNOSTICS,
    DRIVER_ARMING_STATE,
    GAIN,
    JOINT_STATES,
    PRESSURE,
    PRESSURE_REFERENCE,
    REFERENCE,
    VALVE_COMMAND,
    side_topic,
)

from helpers import ROOT

LAYOUT = ROOT / 'config' / 'foxglove' / 'dualpam.json'


def _placed(node):
    if isinstance(node, str):
        return [node]
    return _placed(node['first']) + _placed(node['second'])


def _paths(config):
    return [p['value'] for p in config.get('paths', ())] + (
        [config['topicToRender']] if 'topicToRender' in config else [])


def test_the_layout_places_each_configured_panel_once():
    layout = json.loads(LAYOUT.read_text())
    placed = _placed(layout['layout'])
    assert sorted(placed) == sorted(layout['configById'])
    kinds = {panel.partition('!')[0] for panel in placed}
    assert {'Plot', 'Parameters', 'StateTransitions', 'DiagnosticSummary',
            'DiagnosticStatusPanel'} <= kinds


def test_the_layout_shows_what_the_issue_asks_on_the_graphs_topics():
    configs = json.loads(LAYOUT.read_text())['configById']
    paths = {p for c in configs.values() for p in _paths(c)}
    topics = {p.split('.')[0] for p in paths}
    per_side = {side_topic(s, t) for s in 'ab'
                for t in (PRESSURE, PRESSURE_REFERENCE, VALVE_COMMAND, GAIN)}
    assert topics == {JOINT_STATES, REFERENCE, ERROR_CHANNEL, DRIVER_ARMING_STATE, DIAGNOSTICS,
                      *per_side}
    assert f'{JOINT_STATES}.position[0].@degrees' in paths
    assert f'{REFERENCE}.position[0].@degrees' in paths
    assert {f'/pam_{s}/kp.position[1]' for s in 'ab'} <= paths     # kp_amplification
    for s in 'ab':
        assert {f'/pam_{s}/pressure.fluid_pressure',
                f'/pam_{s}/pressure_reference.fluid_pressure'} <= paths
