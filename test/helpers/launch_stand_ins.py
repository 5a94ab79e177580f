"""Run a launch file against stand-ins of the launch and launch_ros modules.

ROS launch is not installable here, so each class a launch file uses is replaced by a recorder
of its constructor's arguments; a test then checks what `ros2 launch` would be asked to start.
Only the classes named are provided: a launch file that uses another one fails to load.
"""
import runpy
import sys
import types
from pathlib import Path

__all__ = ['Recorded', 'entities', 'launch_description']


class Recorded:
    """Keeps its constructor's arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def launch_description(monkeypatch, path: Path, modules: dict) -> Recorded:
    """``generate_launch_description()`` of the launch file `path`, with `modules`
    (``{module name: [class names]}``) standing in for launch and launch_ros."""
    monkeypatch.setitem(sys.modules, 'launch_ros', types.ModuleType('launch_ros'))
    for name, classes in modules.items():
        module = types.ModuleType(name)
        for cls in classes:
            setattr(module, cls, type(cls, (Recorded,), {}))
        monkeypatch.setitem(sys.modules, name, module)
    return runpy.run_path(str(path))['generate_launch_description']()


def entities(description: Recorded, kind: str) -> list:
    """The entities of class name `kind` in a LaunchDescription, in order."""
    return [e for e in description.args[0] if type(e).__name__ == kind]
