"""The real rig's pure pieces, step by step without rclpy or a board: arming, trips, config.

- `RigSafety`: starts disarmed, arms only on a sample with every sensor in range, trips an
  armed rig on each sample check (saying why once), latches until re-armed, latches board
  faults for good, estop and disarm;
- `RigConfig` / ``config/rig.yaml``: the file holds the declared defaults, unknown or invalid
  values are refused with one line, inconsistent wiring is refused, the plumbing map;
- `LinearCalibration`: offset/gain and two points, hand-computed.
"""
import math

import pytest
import yaml

from dualpam_drivers.daq import rig_safety as rs
from dualpam_drivers.daq.rig_config import SPECS, RigConfig, load_rig_file, rig_values
from dualpam_drivers.daq.sensor_scale import LinearCalibration
from dualpam_drivers.errors import CommandError
from dualpam_drivers.parameters import defaults

CFG = RigConfig.from_values(defaults(SPECS))     # p_trip 750 kPa, margin 0.25 V, +-100 deg


def reading(v_a=1.4, v_b=1.2, angle=30.0, new=True, cal=None):
    """A sample with sensor volts `v_a`, `v_b` (nominal calibration unless `cal`)."""
    cal = cal or CFG.pressure_calibration
    return rs.RigReading((v_a, v_b), (cal[0].value(v_a), cal[1].value(v_b)), angle, new)


def armed():
    s = rs.RigSafety(CFG)
    assert s.check(reading()) is None
    assert s.arm()[0]
    return s


def test_starts_disarmed_and_arms_only_on_a_good_sample():
    s = rs.RigSafety(CFG)
    assert s.state == rs.DISARMED and not s.live
    ok, msg = s.arm()
    assert not ok and 'no sample yet' in msg
    s.check(reading(v_a=0.0))                    # broken wire on A: no trip while disarmed
    assert s.state == rs.DISARMED
    ok, msg = s.arm()
    assert not ok and 'pressure sensor A reads 0.000 V' in msg and s.state == rs.DISARMED
    assert s.check(reading()) is None
    ok, msg = s.arm()
    assert ok and s.live and s.state == rs.ARMED
    assert s.arm() == (True, 'already armed')


@pytest.mark.parametrize('sample, kind, words', [
    (dict(v_a=0.74), 'pressure_sensor', 'pressure sensor A reads 0.740 V'),
    (dict(v_b=5.26), 'pressure_sensor', 'pressure sensor B reads 5.260 V'),
    (dict(v_b=math.nan), 'pressure_sensor', 'pressure sensor B'),
    # 4.004 V on the nominal 250 kPa/V sensor: 751 kPa > 750 kPa
    (dict(v_a=4.004), 'overpressure', 'PAM A at 751.0 kPa, above p_trip_kpa 750'),
    (dict(angle=100.5), 'angle_range', 'angle 100.5 deg outside -100..100 deg'),
    (dict(angle=-100.5), 'angle_range', 'angle -100.5 deg'),
    (dict(angle=math.nan), 'angle_stale', 'no valid angle sample'),
])
def test_each_sample_check_trips_an_armed_rig_once_and_latches(sample, kind, words):
    s = armed()
    msg = s.check(reading(**sample))
    assert msg.startswith(kind + ':') and words in msg
    assert s.state == rs.TRIPPED and not s.live and s.reason == msg
    assert s.check(reading(**sample)) is None    # said once
    assert s.counts[kind] == 1
    assert s.check(reading()) is None and s.state == rs.TRIPPED   # latched: good again
    assert s.arm()[0] and s.live                 # until re-armed


def test_limits_are_inclusive_at_the_edge():
    s = armed()
    for sample in (dict(v_a=0.75), dict(v_a=4.0), dict(angle=100.0), dict(angle=-100.0)):
        assert s.check(reading(**sample)) is None, sample
    assert s.live
    # 5.25 V is inside the wire check but 1062.5 kPa: the overpressure trip, not the wire's
    assert s.check(reading(v_b=5.25)).startswith('overpressure: PAM B at 1062.5 kPa')


def test_stale_angle_trips_after_n_samples_without_a_new_one():
    s = armed()
    n = CFG.angle_stale_samples
    for _ in range(n - 1):
        assert s.check(reading(new=False)) is None
    msg = s.check(reading(new=False))
    assert msg == f'angle_stale: no new angle sample for {n} samples'
    assert not s.arm()[0]                        # still stale
    assert s.check(reading(new=True)) is None
    assert s.arm()[0]


def test_outside_trips_vent_an_armed_rig_and_are_counted_otherwise():
    s = rs.RigSafety(CFG)
    s.check(reading())
    assert s.trip('watchdog', 'no command for 11 samples') is None     # disarmed: counted
    assert s.counts['watchdog'] == 1 and s.state == rs.DISARMED
    assert s.arm()[0]
    assert s.trip('watchdog', 'no command for 11 samples') == \
        'watchdog: no command for 11 samples'
    assert s.state == rs.TRIPPED and s.counts['watchdog'] == 2
    assert s.arm()[0]                            # re-armable
    with pytest.raises(ValueError, match='unknown trip kind'):
        s.trip('gremlins', '')


@pytest.mark.parametrize('kind', sorted(rs.FATAL))
def test_board_faults_latch_for_good(kind):
    s = rs.RigSafety(CFG)
    s.check(reading())
    msg = s.trip(kind, 'detail')                 # even while disarmed: reported once
    assert msg == f'{kind}: detail' and s.state == rs.TRIPPED
    assert s.trip(kind, 'again') is None and s.counts[kind] == 2    # counted, said once
    assert s.check(reading()) is None
    ok, why = s.arm()
    assert not ok and 'restart the driver' in why and not s.live


def test_estop_latches_until_re_armed_and_disarm_keeps_a_trip():
    s = armed()
    assert 'estop' in s.estop() and s.state == rs.ESTOP and not s.live
    assert s.disarm().startswith('estop') and s.state == rs.ESTOP
    assert s.arm()[0] and s.state == rs.ARMED
    assert s.disarm().startswith('disarmed') and s.state == rs.DISARMED
    s.arm()
    s.check(reading(v_a=0.0))
    assert s.disarm().startswith('tripped') and s.state == rs.TRIPPED
    summary = s.summary()
    assert summary['arming'] == 'tripped' and summary['trips.pressure_sensor'] == 1
    assert summary['trip_reason'].startswith('pressure_sensor:')
    assert set(rs.TRIP_KINDS) == {k.split('.', 1)[1] for k in summary if k.startswith('trips.')}


def test_calibrated_pressure_trips_on_the_calibrated_value():
    """A sensor reading 1.1 V at 0 kPa and 240 kPa/V: 4.2 V is (4.2 - 1.1) * 240 = 744 kPa
    (no trip), 4.23 V is 751.2 kPa (trip), although the nominal law says 807.5 kPa."""
    cal = (LinearCalibration(1.1, 240.0), LinearCalibration(1.0, 250.0))
    s = armed()
    assert s.check(reading(v_a=4.2, cal=cal)) is None
    assert 'PAM A at 751.2 kPa' in s.check(reading(v_a=4.23, cal=cal))


# --- calibration -----------------------------------------------------------------------------
def test_linear_calibration_by_hand():
    nominal = LinearCalibration(1.0, 250.0)
    assert nominal.value(3.0) == 500.0 and nominal.raw(500.0) == 3.0
    two = LinearCalibration.two_point(2.0, 0.0, 92.0, 90.0)   # reads 2 deg high, gain 1
    assert two.offset == 2.0 and two.gain == 1.0 and two.value(32.0) == 30.0
    scaled = LinearCalibration.two_point(0.0, 0.0, 4.5, 90.0)  # 0.05 V/deg front end
    assert scaled.gain == 20.0 and scaled.value(1.5) == 30.0
    for args in ((1.0, 0.0, 1.0, 90.0), (0.0, 5.0, 90.0, 5.0)):
        with pytest.raises(ValueError, match='two different'):
            LinearCalibration.two_point(*args)
    with pytest.raises(ValueError, match='must not be 0'):
        LinearCalibration(1.0, 0.0)


# --- config ----------------------------------------------------------------------------------
def test_rig_yaml_holds_the_declared_defaults():
    doc = yaml.safe_load(open('config/rig.yaml'))['/**/daq_driver']['ros__parameters']
    assert load_rig_file('config/rig.yaml') == CFG
    assert rig_values(doc) == defaults(SPECS)
    assert {f'rig.{k}' for k in doc['rig']} == {s.name for s in SPECS}   # every one, once


def test_every_rig_parameter_is_read_only_and_described():
    for spec in SPECS:
        assert spec.read_only and spec.description and spec.name.startswith('rig.')
        if spec.kind in (int, float):
            assert spec.minimum is not None and spec.maximum is not None, spec.name


@pytest.mark.parametrize('block, words', [
    ({'rig': {'p_trip_kpa': 2000.0}}, 'rig.p_trip_kpa must be <= 950'),
    ({'rig': {'sampling': 'timer'}}, 'rig.sampling must be one of'),
    ({'rig': {'first_sample_timeout_s': 0.0}}, 'rig.first_sample_timeout_s must be >= 0.1'),
    ({'rig': {'first_sample_timeout_s': 'soon'}}, 'rig.first_sample_timeout_s must be a number'),
    ({'rig': {'ai_chanel_angle': 3}}, "unknown rig parameter 'rig.ai_chanel_angle'"),
    ({'rig': {'ai_channel_pressure_b': 0}}, 'rig AI channels must differ'),
    ({'rig': {'ao_channel_valve_b': 0}}, 'must differ'),
    ({'rig': {'angle_cal_raw_2': 0.0}}, 'two different raw readings'),
    ({'rig': {'angle_trip_min_deg': 100.0}}, 'angle_trip_min_deg must be <'),
    # 900 kPa on a 250 kPa/V sensor reads 4.6 V; with 200 kPa/V it reads 5.5 V > 5.25 V
    ({'rig': {'p_trip_kpa': 900.0, 'pressure_b_kpa_per_v': 200.0}}, 'beyond the wire check'),
])
def test_bad_rig_files_are_refused_with_one_line(tmp_path, block, words):
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump({'/daq_driver': {'ros__parameters': block}}))
    with pytest.raises(CommandError) as err:
        load_rig_file(path)
    assert words in str(err.value) and '\n' not in str(err.value)


def test_dotted_names_and_integers_for_floats_are_accepted(tmp_path):
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump({'/daq_driver': {'ros__parameters': {
        'rig.p_trip_kpa': 600, 'rig': {'angle_source': 'ai', 'ai_channel_angle': 5}}}}))
    cfg = load_rig_file(path)
    assert cfg.p_trip_kpa == 600.0 and type(cfg.p_trip_kpa) is float
    assert cfg.ai_channels == (0, 1, 5)
    with pytest.raises(CommandError, match='no /plant: ros__parameters block'):
        load_rig_file(path, node='/plant')


def test_the_plumbing_map_reverses_only_a_reversed_valve():
    values = defaults(SPECS)
    values['rig.valve_b_reversed'] = True
    cfg = RigConfig.from_values(values)
    assert cfg.board_volts((7.0, 7.0)) == (7.0, 3.0)          # B: 2 * 5 V - 7 V
    assert cfg.command_volts(cfg.board_volts((6.5, 2.0))) == (6.5, 2.0)
    assert cfg.safe_board_volts == (0.0, 10.0)                # B vents at 10 V on its port


def test_the_commissioning_page_names_every_parameter_and_trip():
    page = open('doc/rig.md', encoding='utf-8').read()
    missing = [s.name for s in SPECS if f'`{s.name}`' not in page]
    assert not missing, missing
    assert all(f'| `{kind}` |' in page for kind in rs.TRIP_KINDS)
