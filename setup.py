"""ament_python set-up for dualpam.

On a ROS install (`colcon build`), setup.cfg sends the console scripts to
`<prefix>/lib/dualpam/`, where `ros2 run dualpam <exe>` looks.  A wheel install (pip, the
venv) puts console scripts in `<prefix>/bin/`; for that case the wheel also carries, under
`lib/dualpam/`, one small launcher per node that execs `<prefix>/bin/<exe>`, so the same
ament lookup finds them.
"""
import os
import runpy
import sys
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'dualpam'

# The node table (executables and tools) is dualpam_bringup/node_table.py, loaded by path: it
# imports nothing, so this works before the package is installed.
TABLE = runpy.run_path(os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                    'dualpam_bringup', 'node_table.py'))
NODES = TABLE['NODES']

LAUNCHER_DIR = os.path.join('build', 'ros_launchers')


def _write_launchers():
    """Write `build/ros_launchers/<exe>` shell launchers that exec `<prefix>/bin/<exe>`."""
    os.makedirs(LAUNCHER_DIR, exist_ok=True)
    paths = []
    for name in NODES:
        path = os.path.join(LAUNCHER_DIR, name)
        with open(path, 'w', encoding='utf-8') as f:
            f.write('#!/bin/sh\n'
                    '# ros2 run launcher for a wheel install: '
                    '<prefix>/lib/dualpam -> <prefix>/bin\n'
                    f'exec "$(dirname "$0")/../../bin/{name}" "$@"\n')
        os.chmod(path, 0o755)
        paths.append(path)
    return paths


data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
    ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml'))),
    ('share/' + PACKAGE + '/config/foxglove', sorted(glob('config/foxglove/*.json'))),
    ('share/' + PACKAGE + '/launch', sorted(glob('launch/*'))),
]
if any(cmd in sys.argv for cmd in ('bdist_wheel', 'editable_wheel')):
    data_files.append(('lib/' + PACKAGE, _write_launchers()))

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['dualpam_*']),
    # the C source of the fake libcaio that the rig emulator compiles (tests, bench rig)
    package_data={'dualpam_sim.rig_emulator': ['*.c']},
    data_files=data_files,
    install_requires=['setuptools', 'numpy', 'numba', 'pyyaml', 'mcap', 'zstandard', 'matplotlib',
                      'foxglove-sdk'],
    zip_safe=True,
    maintainer='dualpam developers',
    maintainer_email='dualpam@example.org',
    description='Adaptforward trajectory tracking of a dual-PAM soft bending actuator.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': TABLE['console_scripts'](),
    },
)
