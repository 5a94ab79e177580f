"""config/dualpam.yaml as rclpy reads it: the shared `/**/<node>` blocks reach both sides."""
import pytest
import yaml

from dualpam_bringup.sim_bringup import default_params_file
from dualpam_control.nodes.position_loop import PositionLoopNode
from dualpam_control.nodes.pressure_loop import PressureLoopNode
from dualpam_drivers.ros.teardown import destroy_nodes


@pytest.mark.parametrize('cls', [PositionLoopNode, PressureLoopNode])
@pytest.mark.parametrize('side', ['a', 'b'])
def test_each_side_gets_its_side_and_the_shared_block(context, cls, side):
    name = cls.__name__.replace('Node', '').replace('Loop', '_loop').lower()
    shared = yaml.safe_load(open(default_params_file()))[f'/**/{name}']['ros__parameters']
    node = cls(context=context, namespace=f'/pam_{side}',
               cli_args=['--ros-args', '--params-file', default_params_file()])
    try:
        assert node.get_parameter('side').value == side
        for key, value in shared.items():
            assert node.get_parameter(key).value == value, key
    finally:
        destroy_nodes([node])


def test_the_shared_block_differs_from_the_defaults_it_could_hide(context, tmp_path):
    """A changed gain in the shared block reaches side B (the file is not just the defaults)."""
    doc = yaml.safe_load(open(default_params_file()))
    doc['/**/position_loop']['ros__parameters']['kp0_kpa_per_deg'] = 0.125
    path = tmp_path / 'changed.yaml'
    path.write_text(yaml.safe_dump(doc))
    node = PositionLoopNode(context=context, namespace='/pam_b',
                            cli_args=['--ros-args', '--params-file', str(path)])
    try:
        assert node.get_parameter('kp0_kpa_per_deg').value == 0.125
        assert node.get_parameter('side').value == 'b'
    finally:
        destroy_nodes([node])


def test_the_shared_position_loop_block_sets_every_live_parameter():
    """The gains and the bounds of the law are all in the file (none left to a hidden default)."""
    from dualpam_control.core.position_loop_config import BOUNDS_SPECS, GAIN_SPECS
    shared = yaml.safe_load(open(default_params_file()))['/**/position_loop']['ros__parameters']
    assert {s.name for s in GAIN_SPECS + BOUNDS_SPECS} <= set(shared)
    assert shared['paper_exact'] is False                   # the bounded law by default
