"""The package's layers, read from the source: one dependency direction, ROS only at the edges.

- `dualpam_drivers` imports no other dualpam package, `dualpam_control` imports drivers only,
  `dualpam_sim` both, `dualpam_bringup` all three (drivers <- control <- sim <- bringup);
- rclpy and the ROS interface packages are imported only in the ROS subpackages (`ros/`,
  `nodes/`), by the bag-scoring command in `dualpam_control/tools/` and in `dualpam_bringup`,
  whose command line and node table stay free of them (``dualpam --help`` and setup.py load
  those);
- every other module imports with rclpy and the ROS interfaces absent (checked in a fresh
  interpreter that refuses to import them).
"""
import ast
import subprocess
import sys

import pytest

from helpers import ROOT

PACKAGES = ('dualpam_drivers', 'dualpam_control', 'dualpam_sim', 'dualpam_bringup')
#: What each package may import of the others.
ALLOWED = {'dualpam_drivers': set(), 'dualpam_control': {'dualpam_drivers'},
           'dualpam_sim': {'dualpam_drivers', 'dualpam_control'},
           'dualpam_bringup': {'dualpam_drivers', 'dualpam_control', 'dualpam_sim'}}
#: Top-level names of ROS Python packages.
ROS = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'sensor_msgs',
       'diagnostic_msgs', 'std_srvs', 'rosgraph_msgs', 'rosidl_runtime_py')
_ROS_OK = {('dualpam_drivers', 'ros'), ('dualpam_drivers', 'nodes'),
           ('dualpam_control', 'nodes'), ('dualpam_control', 'tools'),
           ('dualpam_sim', 'nodes')}
#: The top layer may import ROS anywhere but in these.
_BRINGUP_LIGHT = ('dualpam_bringup', 'dualpam_bringup.cli', 'dualpam_bringup.node_table')


def modules():
    """``{dotted name: path}`` of every module of the four packages."""
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob('*.py')):
            parts = path.relative_to(ROOT).with_suffix('').parts
            name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
            out[name] = path
    return out


def imported(path):
    """Absolute top-level-qualified names a module imports, anywhere in its body."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f'{path}: relative import (use absolute imports)'
            names.add(node.module)
    return names


def is_ros_module(name):
    parts = name.split('.')
    if parts[0] == 'dualpam_bringup':
        return name not in _BRINGUP_LIGHT
    return len(parts) > 1 and (parts[0], parts[1]) in _ROS_OK


def pure_modules():
    return sorted(name for name in modules() if not is_ros_module(name))


def test_the_layers_run_one_way():
    for name, path in modules().items():
        own = name.split('.')[0]
        for target in imported(path):
            top = target.split('.')[0]
            if top in PACKAGES and top != own:
                assert top in ALLOWED[own], f'{name} imports {target}: {own} may import ' \
                    f'only {sorted(ALLOWED[own]) or "no other dualpam package"}'


def test_ros_is_imported_only_at_the_edges():
    for name, path in modules().items():
        ros = sorted(t for t in imported(path) if t.split('.')[0] in ROS)
        if ros:
            assert is_ros_module(name), f'{name} imports {ros}: only ros/ and nodes/ ' \
                'subpackages, dualpam_control.tools and dualpam_bringup (not its cli or ' \
                'node table) may'


def test_the_checks_see_a_violation(tmp_path):
    """The two checks above flag what they should (they are not vacuous)."""
    bad = tmp_path / 'bad.py'
    bad.write_text('import rclpy\nfrom dualpam_sim.physics import plant\n')
    assert {'rclpy', 'dualpam_sim.physics'} <= imported(bad)
    assert not is_ros_module('dualpam_control.core.pid')
    assert is_ros_module('dualpam_control.nodes.position_loop')
    assert is_ros_module('dualpam_bringup.sim_bringup')
    assert not is_ros_module('dualpam_bringup.cli')


_BLOCKER = '''
import importlib.abc, sys
ROS = {ros!r}
class Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ROS:
            raise ImportError('ROS is not available here: ' + name)
sys.meta_path.insert(0, Refuse())
import importlib
for name in {names!r}:
    importlib.import_module(name)
try:
    import rclpy
except ImportError:
    print('refused')
'''


@pytest.mark.slow
def test_pure_modules_import_without_ros():
    names = pure_modules()
    assert {'dualpam_control.core.adaptive_gain', 'dualpam_sim.physics.plant',
            'dualpam_bringup.cli', 'dualpam_bringup.node_table'} <= set(names)
    out = subprocess.run([sys.executable, '-c', _BLOCKER.format(ros=ROS, names=names)],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == 'refused'


@pytest.mark.slow
@pytest.mark.parametrize('name', ['dualpam_control.nodes.position_loop'])
def test_a_node_module_needs_ros(name):
    """The blocker really blocks: a node module fails to import under it."""
    out = subprocess.run([sys.executable, '-c', _BLOCKER.format(ros=ROS, names=[name])],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode != 0 and 'ROS is not available here' in out.stderr
