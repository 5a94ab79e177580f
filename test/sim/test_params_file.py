"""Plant parameter files: what `dualpam calibrate` writes, `--plant-params` and the plant node
load; the shipped config/plant.yaml is the built-in twin."""
from dataclasses import fields, replace

import pytest
import yaml

from dualpam_bringup import cli
from dualpam_drivers.errors import CommandError
from dualpam_drivers.parameters import defaults
from dualpam_sim.physics import plant_config
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import load_plant_params, write_plant_params

from helpers import ROOT


def test_round_trip_keeps_every_field(tmp_path):
    params = replace(PlantParams(), plate_stiffness_nm_per_rad=2.345,
                     friction_slip_n_per_pa=(1e-5, 2e-5, 3e-5), substeps=3)
    path = tmp_path / 'p.yaml'
    write_plant_params(path, params, header='a test\nsecond line')
    assert path.read_text().startswith('# a test\n# second line\n')
    back = load_plant_params(path)
    assert back == params
    assert isinstance(back.friction_slip_n_per_pa, tuple) and isinstance(back.substeps, int)
    doc = yaml.safe_load(path.read_text())
    assert set(doc['plant_params']) == {f.name for f in fields(PlantParams)}


def test_a_file_with_some_fields_keeps_the_other_defaults(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('plant_params:\n  line_length_m: 1.2\n  plate_stiffness_nm_per_rad: 3\n')
    params = load_plant_params(path)
    assert params == replace(PlantParams(), line_length_m=1.2, plate_stiffness_nm_per_rad=3.0)


@pytest.mark.parametrize('text,reason', [
    ('plant_params:\n  no_such_field: 1.0\n', "unknown PlantParams field 'no_such_field'"),
    ('plant_params:\n  line_length_m: fast\n', 'must be a number'),
    ('plant_params:\n  substeps: 1.5\n', 'must be an integer'),
    ('plant_params:\n  friction_slip_n_per_pa: 1e-5\n', 'must be a list'),
    ('plant_params:\n  bending_mode_hz: -1.0\n', 'must be > 0'),
    ('other: {}\n', "expected a mapping 'plant_params'"),
    ('plant_params: [1, 2\n', 'not YAML'),
])
def test_bad_files_are_refused_with_one_line(tmp_path, text, reason):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(CommandError) as err:
        load_plant_params(path)
    assert reason in str(err.value) and str(path) in str(err.value)
    assert '\n' not in str(err.value)
    with pytest.raises(CommandError, match='cannot read'):
        load_plant_params(tmp_path / 'missing.yaml')


def test_shipped_config_is_the_built_in_calibrated_twin():
    path = ROOT / 'config' / 'plant.yaml'
    assert load_plant_params(path) == PlantParams()
    assert 'dualpam calibrate' in path.read_text().splitlines()[1]   # the command that made it


def test_plant_node_settings_load_the_file(tmp_path):
    path = tmp_path / 'p.yaml'
    write_plant_params(path, replace(PlantParams(), line_length_m=1.1))
    values = {**defaults(plant_config.SPECS), 'plant_params_file': str(path)}
    cfg = plant_config.PlantConfig.from_values(values)
    assert cfg.plant_params().line_length_m == 1.1
    assert plant_config.PlantConfig.from_values(defaults(plant_config.SPECS)).plant_params() \
        == PlantParams()
    path.write_text('plant_params:\n  nope: 1\n')
    with pytest.raises(ValueError, match='plant_params_file: .*nope'):
        plant_config.PlantConfig.from_values({**values, 'plant_params_file': str(path)})


@pytest.mark.parametrize('command', [
    ['sim', '--duration', '1'], ['main', '--out', 'run'], ['experiment', 'paper', '--out', 'o'],
    ['experiment', 'demo', '--out', 'o'], ['experiment', 'gain-sweep', '--out', 'o'],
    ['characterize', '--out', 'o']], ids=lambda c: ' '.join(c[:2]))
def test_every_command_refuses_a_bad_file_before_it_starts(command, tmp_path, monkeypatch,
                                                          capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'bad.yaml').write_text('plant_params:\n  nope: 1\n')
    assert cli.main([*command, '--plant-params', 'bad.yaml']) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "unknown PlantParams field 'nope'" in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bad.yaml']     # nothing written
