"""`colcon build` of the package in a workspace, as a ROS user builds it.

The tracked files of this tree are copied into ``<ws>/src/dualpam`` and built with colcon's
ament_python support (colcon-ros).  The install must hold what ``ros2 run`` and
``ros2 launch`` look for: every node executable and ``dualpam`` in ``lib/dualpam/``, the
ament index marker, ``share/dualpam`` with package.xml, config and launch files, and the four
Python packages, importable from the install (not from this tree).
"""
import os
import shutil
import subprocess
import sys

import pytest

from dualpam_bringup.node_table import NODES, TOOLS

from helpers import BIN, ROOT

pytestmark = pytest.mark.slow

PACKAGES = ('dualpam_drivers', 'dualpam_control', 'dualpam_sim', 'dualpam_bringup')


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    ws = tmp_path_factory.mktemp('ws')
    src = ws / 'src' / 'dualpam'
    files = subprocess.run(['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split('\0')
    for name in filter(None, files):
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    env = {k: v for k, v in os.environ.items() if k != 'AMENT_PREFIX_PATH'}
    done = subprocess.run([str(BIN / 'colcon'), 'build'], cwd=ws, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return ws / 'install' / 'dualpam'


def test_every_executable_is_where_ros2_run_looks(install):
    for exe in (*NODES, *TOOLS):
        path = install / 'lib' / 'dualpam' / exe
        assert path.is_file() and os.access(path, os.X_OK), exe


def test_the_share_and_the_ament_index_are_installed(install):
    share = install / 'share' / 'dualpam'
    assert (share / 'package.xml').read_text() == (ROOT / 'package.xml').read_text()
    for folder in ('config', 'launch'):
        for path in (p for p in (ROOT / folder).rglob('*') if p.is_file()):
            assert (share / path.relative_to(ROOT)).is_file(), path
    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'dualpam').is_file()


def test_the_installed_packages_and_entry_points_are_the_ones_built(install):
    site = next(install.glob('lib/python3*/site-packages'))
    probe = ('import importlib, importlib.metadata as m\n'
             f'for name in {PACKAGES!r}:\n'
             '    print(importlib.import_module(name).__file__)\n'
             "eps = {e.name: e.value for e in m.distribution('dualpam').entry_points}\n"
             "print(eps['dualpam'], eps['plant'])\n")
    out = subprocess.run([sys.executable, '-c', probe], cwd=install, capture_output=True,
                         text=True, env={**os.environ, 'PYTHONPATH': str(site)}, check=True)
    lines = out.stdout.split('\n')
    for line in lines[:len(PACKAGES)]:
        assert line.startswith(str(site)), line
    assert lines[len(PACKAGES)] == ('dualpam_bringup.cli:main '
                                    'dualpam_bringup.node_table:executables.plant')
