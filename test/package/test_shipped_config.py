"""The shipped parameters file, the parameter specs and the launch file agree with the code.

- config/dualpam.yaml holds the paper's defaults: every value equals the default the node
  declares (which come from the core's dataclasses and dualpam_drivers.rig), and names only
  parameters the node declares (rclpy would silently ignore a misspelt one);
- every parameter has a description, numbers a range; the pure config objects build from the
  defaults (the paper's values) and refuse inconsistent sets;
- launch/sim.launch.py and the bring-up (`dualpam sim`) start the graph of the node table,
  whose console scripts run every node through the signal-safe entry.
"""
import ast
import importlib

import pytest
import yaml

from dualpam_bringup import node_table
from dualpam_bringup import sim_bringup as bringup
from dualpam_control.core import position_loop_config, pressure_loop_config, reference_config
from dualpam_control.core.compensator import CompensatorConfig
from dualpam_drivers.daq import driver_config
from dualpam_drivers.parameters import defaults
from dualpam_drivers.ros import executable
from dualpam_drivers.ros.params import descriptor
from dualpam_sim.physics import plant_config

from helpers import ROOT

SPECS = {
    'plant': plant_config.SPECS, 'daq_driver': driver_config.SPECS,
    'reference': reference_config.SPECS, 'position_loop': position_loop_config.SPECS,
    'pressure_loop': pressure_loop_config.SPECS,
}
#: Values the file sets on purpose to something else than the declared default.
PER_SIDE = {('position_loop', 'side'), ('pressure_loop', 'side')}


def load_config():
    return yaml.safe_load((ROOT / 'config' / 'dualpam.yaml').read_text())


def test_config_holds_the_declared_defaults():
    config = load_config()
    shared = config.pop('/**')['ros__parameters']
    seen = set()
    for key, body in config.items():
        exe = key.rsplit('/', 1)[-1]
        specs = {s.name: s for s in SPECS[exe]}
        seen.add(exe)
        for name, value in {**shared, **body['ros__parameters']}.items():
            if name not in specs:
                assert name in shared, f'{key}: {name} is not a parameter of {exe}'
                continue
            if (exe, name) in PER_SIDE:
                assert value == key.split('/')[-2][-1]    # /**/pam_b/... -> side b
                continue
            assert value == specs[name].default, f'{key}: {name}'
            assert type(value) is type(specs[name].default), f'{key}: {name} type'
    assert seen == set(SPECS)


@pytest.mark.parametrize('exe', sorted(SPECS))
def test_every_parameter_has_a_description_and_numbers_a_range(exe):
    for spec in SPECS[exe]:
        d = descriptor(spec)
        assert d.description, spec.name
        if spec.kind in (int, float):
            assert spec.minimum is not None and spec.maximum is not None, spec.name
            spec.check(spec.default)


def test_launch_file_and_bringup_start_the_node_table_graph():
    tree = ast.parse((ROOT / 'launch' / 'sim.launch.py').read_text())
    imported = {(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                for a in n.names}
    assert ('dualpam_bringup.node_table', 'GRAPH') in imported
    loop = next(n for n in ast.walk(tree)
                if isinstance(n, ast.For) and getattr(n.iter, 'id', '') == 'GRAPH')
    nodes = [c for c in ast.walk(loop) if isinstance(c, ast.Call)
             and getattr(c.func, 'id', '') == 'Node']
    assert len(nodes) == 1                               # one Node per row of the table
    assert {'executable', 'namespace'} <= {k.arg for k in nodes[0].keywords}
    assert bringup.GRAPH is node_table.GRAPH
    assert {exe for exe, _ in node_table.GRAPH} <= set(node_table.NODES)


def test_console_scripts_run_each_node_module_through_the_signal_safe_entry(monkeypatch):
    """Each node's console script calls `executable.run_module` with that node's module."""
    ran = []
    monkeypatch.setattr(executable, 'run_module', ran.append)
    lines = node_table.console_scripts()
    nodes = {}
    for line in lines:
        name, target = (part.strip() for part in line.split('='))
        module, attrs = target.split(':')
        obj = importlib.import_module(module)
        for attr in attrs.split('.'):
            obj = getattr(obj, attr)
        nodes[name] = obj
    assert set(nodes) == set(node_table.NODES) | set(node_table.TOOLS)
    for name, (module, _) in node_table.NODES.items():
        nodes[name]()
        assert ran[-1] == module
    assert len(ran) == len(node_table.NODES)


def test_configs_built_from_the_defaults():
    pos = position_loop_config.PositionLoopConfig.from_values(
        defaults(position_loop_config.SPECS))
    assert pos.compensator == CompensatorConfig()        # the paper's gains and method
    assert (pos.side, pos.sample_period_s, pos.p_atm_pa) == ('a', 0.002, 101325.0)
    pres = pressure_loop_config.PressureLoopConfig.from_values(
        defaults(pressure_loop_config.SPECS))
    assert (pres.delay, pres.timeout_samples, pres.centre_v) == (1, 5, 5.0)
    ref = reference_config.ReferenceConfig.from_values(
        {**defaults(reference_config.SPECS), 'repeats': 2})
    assert ref.generator.duration_s == 2 * 7 * 8.0       # 7 periods of 8 s, played twice
    plant = plant_config.PlantConfig.from_values(
        {**defaults(plant_config.SPECS), 'sample_rate_hz': 1000.0, 'duration_s': 1.5})
    assert (plant.sample_period_ns, plant.n_samples) == (1_000_000, 1500)
    assert plant.plant_params().sample_period_s == 0.001
    assert plant_config.PlantConfig.from_values(defaults(plant_config.SPECS)).n_samples is None


@pytest.mark.parametrize('config, change, why', [
    (position_loop_config.PositionLoopConfig, {'p_start_kpa': 800.0}, 'p_start_kpa'),
    (position_loop_config.PositionLoopConfig, {'kp0_kpa_per_deg': 0.0}, 'kp0'),
    (pressure_loop_config.PressureLoopConfig, {'valve_centre_v': 0.0}, 'valve_centre_v'),
    (reference_config.ReferenceConfig, {'kind': 'table'}, 'table_csv'),
])
def test_configs_refuse_inconsistent_values(config, change, why):
    specs = {position_loop_config.PositionLoopConfig: position_loop_config.SPECS,
             pressure_loop_config.PressureLoopConfig: pressure_loop_config.SPECS,
             reference_config.ReferenceConfig: reference_config.SPECS}[config]
    with pytest.raises(ValueError, match=why):
        config.from_values({**defaults(specs), **change})
