"""Parameters of the nodes: start-up values and the real SetParameters service (`ros2 param set`).

Each test runs a node and a client node in an isolated rclpy context on one executor, in a
DDS domain of their own (the ``quiet_domain_id`` fixture).
"""
import math

import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from dualpam_control.core.compensator import Method
from dualpam_control.core.gain_bounds import GainBounds
from dualpam_control.nodes.position_loop import PositionLoopNode
from dualpam_control.nodes.pressure_loop import PressureLoopNode
from dualpam_drivers.nodes.daq_driver import DaqDriverNode
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes


@pytest.fixture
def ros(quiet_domain_id):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=quiet_domain_id)
    executor = make_executor('events', context)
    made = []

    class Ros:
        def add(self, node):
            made.append(node)
            executor.add_node(node)
            return node

        def client(self, target):
            node = self.add(rclpy.create_node(f'client_{len(made)}', context=context))
            client = AsyncParameterClient(node, target.get_fully_qualified_name())
            assert self.wait(lambda: client.services_are_ready()), _unready(node, target)
            return client

        def wait(self, predicate, timeout_s=10.0):
            import time
            end = time.monotonic() + timeout_s
            while time.monotonic() < end:
                if predicate():
                    return True
                executor.spin_once(timeout_sec=0.02)
            return predicate()

        def call(self, future):
            assert self.wait(future.done), 'service call did not complete'
            return future.result()

    yield Ros(), context
    executor.shutdown()                     # first: it holds its nodes' handles until then
    destroy_nodes(made)
    rclpy.try_shutdown(context=context)


def _unready(node, target):
    """What `node` sees of `target`'s parameter services: the nodes of that name in the graph
    and, per service, how many servers and clients it has."""
    fqn = target.get_fully_qualified_name()
    named = [n for n in node.get_node_names_and_namespaces() if n[0] == target.get_name()]
    counts = {srv: (node.count_services(f'{fqn}/{srv}'), node.count_clients(f'{fqn}/{srv}'))
              for srv in ('get_parameters', 'set_parameters', 'set_parameters_atomically',
                          'describe_parameters', 'get_parameter_types', 'list_parameters')}
    return f'parameter services of {fqn} not ready; nodes named so: {named}; ' \
        f'(servers, clients): {counts}'


def _set(ros, client, **values):
    """Set parameters one by one (SetParameters); returns the list of SetParametersResult."""
    return ros.call(client.set_parameters(
        [Parameter(k, value=v) for k, v in values.items()])).results


def test_integer_accepted_for_float_and_applied_to_the_core(ros):
    ros, ctx = ros
    node = ros.add(PositionLoopNode(context=ctx))
    client = ros.client(node)
    before = node.compensator.config
    (res,) = _set(ros, client, kp0_kpa_per_deg=1)        # an INTEGER on the wire
    assert res.successful, res.reason
    param = node.get_parameter('kp0_kpa_per_deg')
    assert param.type_ == Parameter.Type.DOUBLE and param.value == 1.0
    assert node.compensator.config.outer.kp0_kpa_per_deg == 1.0
    assert node.compensator.config is not before


def test_a_number_as_yaml_1_1_text_is_accepted_for_float(ros):
    """``ros2 param set node ki_kpa_per_deg_s 2e-05`` sends a STRING: YAML 1.1 has no float
    without a dot."""
    ros, ctx = ros
    node = ros.add(PositionLoopNode(context=ctx))
    client = ros.client(node)
    (res,) = _set(ros, client, ki_kpa_per_deg_s='3e-05')
    assert res.successful, res.reason
    param = node.get_parameter('ki_kpa_per_deg_s')
    assert param.type_ == Parameter.Type.DOUBLE and param.value == 3e-05
    assert node.compensator.config.outer.ki_kpa_per_deg_s == 3e-05
    for text in ('nan', 'inf', '3e-05 kPa'):       # no finite number: the type is refused
        (res,) = _set(ros, client, ki_kpa_per_deg_s=text)
        assert not res.successful and 'type' in res.reason.lower(), (text, res.reason)
    assert node.get_parameter('ki_kpa_per_deg_s').value == 3e-05


@pytest.mark.parametrize('name, value, why', [
    ('kp0_kpa_per_deg', 1000.0, 'out of range'),            # descriptor range [1e-6, 100]
    ('kp0_kpa_per_deg', math.nan, ''),                      # NaN
    ('kp0_kpa_per_deg', 'fast', 'type'),                    # wrong type
    ('kp0_kpa_per_deg', 0.0, 'out of range'),               # the core needs > 0: so does the range
    ('mu', -0.1, 'out of range'),
    ('method', 'pid_xx', 'must be one of'),
    ('p_max_kpa', 400.0, 'read-only'),                      # hardware limit
])
def test_invalid_value_refused_with_reason_and_nothing_changes(ros, name, value, why):
    ros, ctx = ros
    node = ros.add(PositionLoopNode(context=ctx))
    client = ros.client(node)
    config, values = node.compensator.config, dict(node.params.values)
    (res,) = _set(ros, client, **{name: value})
    assert not res.successful
    assert why.lower() in res.reason.lower() and res.reason
    assert node.compensator.config is config
    assert node.params.values == values
    assert node.get_parameter('kp0_kpa_per_deg').value == 0.08


def test_atomic_batch_with_one_bad_value_changes_nothing(ros):
    ros, ctx = ros
    node = ros.add(PositionLoopNode(context=ctx))
    client = ros.client(node)
    config = node.compensator.config
    res = ros.call(client.set_parameters_atomically([
        Parameter('ki_kpa_per_deg_s', value=1e-3), Parameter('b1_deg_per_s', value=0.0)])).result
    assert not res.successful and 'b1_deg_per_s' in res.reason
    assert node.compensator.config is config
    assert node.get_parameter('ki_kpa_per_deg_s').value == 2.0e-5


@pytest.mark.parametrize('values, why', [
    ({'leak_d1_deg_per_s': 150.0}, 'leak_d1_deg_per_s (150 deg/s) must be < guard_d1_deg_per_s'),
    ({'guard_d2_deg_per_s2': 1.5}, 'leak_d2_deg_per_s2 (2 deg/s^2) must be < guard_d2_deg_per_s2'),
    ({'leak_tau_s': 0.0}, 'out of range'),                  # the leak needs tau > 0
    ({'kp_max_ratio': 0.5}, 'out of range'),                # a ceiling below K_P(0)
    ({'paper_exact': 'yes'}, 'type'),
])
def test_bad_bounds_of_the_law_are_refused_with_reason(ros, values, why):
    ros, ctx = ros
    node = ros.add(PositionLoopNode(context=ctx))
    client = ros.client(node)
    config, params = node.compensator.config, dict(node.params.values)
    (res,) = _set(ros, client, **values)
    assert not res.successful and why.lower() in res.reason.lower(), res.reason
    assert node.compensator.config is config and node.params.values == params


def test_bounds_of_the_law_are_live_and_set_together(ros):
    ros, ctx = ros
    node = ros.add(PositionLoopNode(context=ctx))
    client = ros.client(node)
    assert node.compensator.config.adaptive.bounds == GainBounds()   # bounded by default
    # leak 150 deg/s alone is refused (guard 100 deg/s); with guard 200 in the same atomic set
    # the two are consistent.
    res = ros.call(client.set_parameters_atomically([
        Parameter('guard_d1_deg_per_s', value=200.0),
        Parameter('leak_d1_deg_per_s', value=150.0)])).result
    assert res.successful, res.reason
    bounds = node.compensator.config.adaptive.bounds
    assert (bounds.leak_d1_deg_per_s, bounds.guard_d1_deg_per_s) == (150.0, 200.0)
    (res,) = _set(ros, client, paper_exact=True)
    assert res.successful, res.reason
    assert node.compensator.config.adaptive.bounds.paper_exact is True


def test_method_switch_through_the_service(ros):
    ros, ctx = ros
    node = ros.add(PositionLoopNode(context=ctx))
    client = ros.client(node)
    for method in ('pid', 'pid_ff', 'pid_af'):
        (res,) = _set(ros, client, method=method)
        assert res.successful, res.reason
        assert node.compensator.config.method is Method(method)


def test_params_file_integer_for_float_and_side(ros, tmp_path):
    ros, ctx = ros
    f = tmp_path / 'p.yaml'
    f.write_text('/pam_b/position_loop:\n  ros__parameters:\n'
                 '    side: b\n    kp0_kpa_per_deg: 1\n    p_max_kpa: 400\n')
    node = ros.add(PositionLoopNode(context=ctx, namespace='/pam_b',
                                    cli_args=['--ros-args', '--params-file', str(f)]))
    assert node.get_parameter('kp0_kpa_per_deg').type_ == Parameter.Type.DOUBLE
    assert node.compensator.config.outer.kp0_kpa_per_deg == 1.0
    assert node.compensator.limits.p_max_kpa == 400.0
    assert node.params.config.side == 'b'


def test_invalid_start_up_value_is_a_clear_error(ros, tmp_path):
    ros, ctx = ros
    f = tmp_path / 'p.yaml'
    f.write_text('/daq_driver:\n  ros__parameters:\n    vent_v: 11.0\n')
    with pytest.raises(rclpy.exceptions.ParameterException, match='vent_v'):
        DaqDriverNode(context=ctx, cli_args=['--ros-args', '--params-file', str(f)])


def test_inner_gains_live_and_hardware_limits_read_only(ros):
    ros, ctx = ros
    node = ros.add(PressureLoopNode(context=ctx))
    client = ros.client(node)
    (ok,) = _set(ros, client, p_v_per_kpa=2)
    assert ok.successful and node.params.config.gains.p_v_per_kpa == 2.0
    for name, value in (('valve_max_v', 9.0), ('valve_centre_v', 4.0),
                        ('reference_delay_samples', 0)):
        (res,) = _set(ros, client, **{name: value})
        assert not res.successful and 'read-only' in res.reason


def test_command_line_integer_for_float_keeps_the_descriptor(ros):
    ros, ctx = ros
    node = ros.add(PositionLoopNode(context=ctx, cli_args=[
        '--ros-args', '-p', 'kp0_kpa_per_deg:=1', '-p', 'p_max_kpa:=400']))
    param = node.get_parameter('kp0_kpa_per_deg')
    assert param.type_ == Parameter.Type.DOUBLE and param.value == 1.0
    assert node.compensator.config.outer.kp0_kpa_per_deg == 1.0
    for name, spec in (('kp0_kpa_per_deg', (1e-6, 100.0, False)),
                       ('p_max_kpa', (0.0, 1000.0, True))):
        d = node.describe_parameter(name)
        rng = d.floating_point_range[0]
        assert (rng.from_value, rng.to_value, d.read_only) == spec
        assert d.type == Parameter.Type.DOUBLE.value and not d.dynamic_typing
    client = ros.client(node)
    (res,) = _set(ros, client, p_max_kpa=300.0)
    assert not res.successful and 'read-only' in res.reason


@pytest.mark.parametrize('given, error', [
    ("'fast'", rclpy.exceptions.InvalidParameterTypeException),   # a string for a float
    ('1000', rclpy.exceptions.InvalidParameterValueException),    # an integer out of range
])
def test_wrong_start_up_values_for_a_float_are_refused(ros, tmp_path, given, error):
    ros, ctx = ros
    f = tmp_path / 'p.yaml'
    f.write_text(f'/position_loop:\n  ros__parameters:\n    kp0_kpa_per_deg: {given}\n')
    with pytest.raises(error, match='kp0_kpa_per_deg'):
        PositionLoopNode(context=ctx, cli_args=['--ros-args', '--params-file', str(f)])


# --- every descriptor bound is a value the node accepts; just outside it is refused ----------

def _tables():
    """(table name, specs, build, base values) of every node's parameter table."""
    from dualpam_control.core import position_loop_config, pressure_loop_config, reference_config
    from dualpam_drivers.bags.record_options import RECORD_PARAMS, RecordOptions
    from dualpam_drivers.daq import driver_config
    from dualpam_drivers.foxglove_view import BRIDGE_PARAMS, BridgeOptions
    from dualpam_drivers.nodes.player import PLAY_PARAMS, PlayOptions
    from dualpam_sim.physics import plant_config
    return [
        ('position_loop', position_loop_config.SPECS,
         position_loop_config.PositionLoopConfig.from_values, {}),
        ('pressure_loop', pressure_loop_config.SPECS,
         pressure_loop_config.PressureLoopConfig.from_values, {}),
        ('reference', reference_config.SPECS, reference_config.ReferenceConfig.from_values, {}),
        ('daq_driver', driver_config.SPECS, driver_config.DriverConfig.from_values, {}),
        ('plant', plant_config.SPECS, plant_config.PlantConfig.from_values, {}),
        ('recorder', RECORD_PARAMS, RecordOptions.from_parameters, {}),
        ('player', PLAY_PARAMS, PlayOptions.from_parameters, {'bag': 'run.mcap'}),
        ('foxglove_bridge', BRIDGE_PARAMS, BridgeOptions.from_parameters, {}),
    ]


#: The daq_driver's lower/upper pairs that share one range: a descriptor's range cannot say
#: lower < upper, so the inner ends (the lower one's maximum, the upper one's minimum) are
#: values no consistent set reaches, and the node refuses them naming the pair.
_SHARED_RANGE_PAIRS = [('valve_min_v', 'valve_max_v'),
                       ('pressure_sensor_min_v', 'pressure_sensor_max_v'),
                       ('angle_min_deg', 'angle_max_deg')]
_INNER_ENDS = {(lower, 'maximum') for lower, _ in _SHARED_RANGE_PAIRS} | \
    {(upper, 'minimum') for _, upper in _SHARED_RANGE_PAIRS}


def _bound_cases():
    return [pytest.param(table, spec.name, end, id=f'{table}.{spec.name}.{end}')
            for table, specs, _, _ in _tables() for spec in specs
            for end in ('minimum', 'maximum')
            if getattr(spec, end) is not None
            and not (table == 'daq_driver' and (spec.name, end) in _INNER_ENDS)]


def _candidates(spec):
    """Values of a numeric spec to try as companions: default, bounds and the middle."""
    values = {spec.default}
    for v in (spec.minimum, spec.maximum):
        if v is not None:
            values.add(v)
    if spec.minimum is not None and spec.maximum is not None:
        mid = (spec.minimum + spec.maximum) / 2
        values.add(int(mid) if spec.kind is int else float(mid))
    return [spec.kind(v) for v in values]


def _accepted(specs, build, values):
    from dualpam_drivers.parameters import checked_build
    try:
        checked_build(specs, build, values)
    except (TypeError, ValueError):
        return False
    return True


def _reachable(specs, build, values):
    """Whether some companion values (one or two other numeric parameters at a candidate)
    make `values` a set the node accepts."""
    import itertools
    if _accepted(specs, build, values):
        return True
    changed = {name for name in values if values[name] != next(
        s.default for s in specs if s.name == name)}
    others = [s for s in specs if s.kind in (int, float) and s.name not in changed]
    for s in others:
        if any(_accepted(specs, build, {**values, s.name: c}) for c in _candidates(s)):
            return True
    for a, b in itertools.combinations(others, 2):
        for ca in _candidates(a):
            if any(_accepted(specs, build, {**values, a.name: ca, b.name: cb})
                   for cb in _candidates(b)):
                return True
    return False


@pytest.mark.parametrize('table, name, end', _bound_cases())
def test_descriptor_bound_is_accepted_and_just_outside_refused(table, name, end):
    from dualpam_drivers.parameters import defaults
    from dualpam_drivers.ros.params import descriptor
    _, specs, build, base = next(t for t in _tables() if t[0] == table)
    spec = next(s for s in specs if s.name == name)
    bound = getattr(spec, end)
    # the ROS descriptor advertises exactly this bound
    d = descriptor(spec)
    rng = (d.floating_point_range if spec.kind is float else d.integer_range)[0]
    assert (rng.from_value if end == 'minimum' else rng.to_value) == bound
    values = {**defaults(specs), **base}
    assert _reachable(specs, build, {**values, name: spec.kind(bound)}), \
        f'{table}: {name} = {bound} (its {end}) is refused with every companion tried'
    if spec.kind is float:
        outside = math.nextafter(bound, -math.inf if end == 'minimum' else math.inf)
    else:
        outside = bound - 1 if end == 'minimum' else bound + 1
    assert not _accepted(specs, build, {**values, name: outside})


@pytest.mark.parametrize('lower, upper', _SHARED_RANGE_PAIRS)
def test_the_inner_ends_of_a_shared_range_are_refused_naming_the_pair(lower, upper):
    from dualpam_drivers.daq import driver_config
    from dualpam_drivers.parameters import checked_build, defaults
    specs, build = driver_config.SPECS, driver_config.DriverConfig.from_values
    spec = {s.name: s for s in specs}
    assert (spec[lower].minimum, spec[lower].maximum) == (spec[upper].minimum,
                                                          spec[upper].maximum)
    top, bottom = spec[lower].maximum, spec[upper].minimum
    values = defaults(specs)
    for inner in ({lower: top}, {upper: bottom}):
        assert not _reachable(specs, build, {**values, **inner})
    with pytest.raises(ValueError, match=f'{lower} must be < {upper}'):
        checked_build(specs, build, {**values, lower: top, upper: top})
    checked_build(specs, build, {**values, lower: bottom, upper: top})   # the outer ends: fine
