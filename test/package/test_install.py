"""The package as a ROS install sees it: ament index, `ros2 run` lookup, share/ contents.

`./run test` installs dualpam into the venv before the suite runs; these tests check that
install the way ros2cli does, independently of setuptools.
"""
import importlib
import os
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from helpers import ROOT

#: The node table that setup.py reads: {exe: (module, node class)}.
NODES = importlib.import_module('dualpam_bringup.node_table').NODES


def ros2_run_executable(package, executable):
    """ros2cli's lookup (ros2run.api.get_executable_path): <prefix>/lib/<pkg>/<exe>, executable."""
    from ament_index_python.packages import get_package_prefix
    path = os.path.join(get_package_prefix(package), 'lib', package, executable)
    return path if os.path.isfile(path) and os.access(path, os.X_OK) else None


@pytest.fixture
def venv_prefix(monkeypatch):
    monkeypatch.setenv('AMENT_PREFIX_PATH', sys.prefix)
    return pathlib.Path(sys.prefix)


def test_package_is_in_the_ament_index(venv_prefix):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    assert pathlib.Path(get_package_prefix('dualpam')) == venv_prefix
    share = pathlib.Path(get_package_share_directory('dualpam'))
    assert (share / 'package.xml').read_text() == (ROOT / 'package.xml').read_text()
    for cfg in (ROOT / 'config').glob('*.yaml'):
        assert (share / 'config' / cfg.name).is_file()
    layout = ROOT / 'config' / 'foxglove' / 'dualpam.json'
    assert (share / 'config' / 'foxglove' / layout.name).read_text() == layout.read_text()


@pytest.mark.parametrize('exe', sorted(NODES))
def test_ros2_run_finds_every_node_executable(venv_prefix, exe):
    path = ros2_run_executable('dualpam', exe)
    assert path is not None, f'ros2 run dualpam {exe} would fail: no executable in lib/dualpam'
    # The launcher must reach the console script of the same name, which runs the node
    # through the node table's signal-safe entry (test_node_config checks it runs `module`).
    target = venv_prefix / 'bin' / exe
    assert target.is_file() and os.access(target, os.X_OK)
    text = target.read_text()
    assert 'from dualpam_bringup.node_table import executables' in text
    assert f'executables.{exe}()' in text


def test_node_table_names_importable_mains_and_classes():
    for exe, (module, cls) in NODES.items():
        mod = importlib.import_module(module)
        assert callable(mod.main), exe
        assert isinstance(getattr(mod, cls), type), exe


def test_package_xml_is_format_3_ament_python():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'dualpam'
    exec_deps = {e.text for e in root.findall('exec_depend')}
    assert {'rclpy', 'std_msgs', 'sensor_msgs', 'diagnostic_msgs', 'rcl_interfaces',
            'std_srvs'} <= exec_deps
    assert 'python3-pytest' in {e.text for e in root.findall('test_depend')}
    assert root.find('export/build_type').text == 'ament_python'


def test_setup_cfg_sends_scripts_to_lib_dualpam():
    import configparser
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / 'setup.cfg')
    assert cfg['develop']['script_dir'] == '$base/lib/dualpam'
    assert cfg['install']['install_scripts'] == '$base/lib/dualpam'


@pytest.mark.slow
def test_dualpam_help_lists_every_subcommand_with_its_help_in_one_column():
    from dualpam_bringup.cli import SUBCOMMANDS
    out = subprocess.run([sys.executable, '-m', 'dualpam_bringup.cli', '--help'],
                         capture_output=True, text=True, check=True).stdout
    rows = out.split('subcommands:\n', 1)[1].splitlines()
    assert [row.split('  ')[1] for row in rows] == list(SUBCOMMANDS)
    columns = {row.index(help_) for row, (_, help_) in zip(rows, SUBCOMMANDS.values())}
    assert len(columns) == 1, rows


@pytest.mark.slow
@pytest.mark.parametrize('name',
                         sorted(importlib.import_module('dualpam_bringup.cli').SUBCOMMANDS))
def test_each_subcommand_has_help(name):
    out = subprocess.run([sys.executable, '-m', 'dualpam_bringup.cli', *name.split(), '--help'],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f'usage: dualpam {name}')


@pytest.mark.slow
@pytest.mark.parametrize('group', ['bench', 'experiment'])
def test_a_group_s_help_lists_its_subcommands(group):
    from dualpam_bringup.cli import SUBCOMMANDS
    out = subprocess.run([sys.executable, '-m', 'dualpam_bringup.cli', group, '--help'],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    rows = out.stdout.split('subcommands:\n', 1)[1].splitlines()
    assert [row.split('  ')[1] for row in rows] == [n for n in SUBCOMMANDS
                                                   if n.startswith(f'{group} ')]


@pytest.mark.slow
def test_installed_commands_find_the_params_file_without_sourcing(tmp_path):
    """The venv's dualpam works without AMENT_PREFIX_PATH: the share dir is beside sys.prefix."""
    env = {k: v for k, v in os.environ.items() if k != 'AMENT_PREFIX_PATH'}
    out = subprocess.run([sys.executable, '-c', 'from dualpam_bringup.sim_bringup import '
                          'default_params_file as f; print(f())'],
                         cwd=tmp_path, env=env, capture_output=True, text=True, check=True)
    path = pathlib.Path(out.stdout.strip())
    assert path == pathlib.Path(sys.prefix) / 'share' / 'dualpam' / 'config' / 'dualpam.yaml'
    assert path.read_text() == (ROOT / 'config' / 'dualpam.yaml').read_text()
