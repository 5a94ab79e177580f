"""Characterisation on the simulated plant shows the hysteresis trends of paper Sec. II-B.

Protocols (a) and (b) at a 16 s cycle (quasi-static for this plant: its mechanical lag is
about 0.15 s), and (a) again at 32 s for rate independence; one vectorised run (~15 s).
"""
import argparse
import csv

import numpy as np
import pytest

from dualpam_drivers.errors import CommandError
from dualpam_sim.experiments import characterize, hysteresis_trends

PERIOD_S = 16.0


class Measured:
    """A protocol run as these tests read it: PAM A's pressure, the angle, the dead-zones."""

    def __init__(self, protocol_run):
        self.record = protocol_run.record
        self.p_kpa = protocol_run.record.p_kpa[:, 0]
        self.angle_deg = protocol_run.record.theta_deg
        self.zones = protocol_run.zones


@pytest.fixture(scope='module')
def records():
    fast = characterize.protocols(PERIOD_S)
    slow_a = characterize.protocols(2 * PERIOD_S, cycles=3)[0]
    runs = characterize.run_protocols(fast + (slow_a,), seed=0)
    return {'a': Measured(runs[0]), 'b': Measured(runs[1]), 'a_slow': Measured(runs[2]),
            'runs': runs}


def widths(record, key):
    return np.array([getattr(lp, key) for lp in record.zones.loops])


@pytest.mark.slow
def test_every_cycle_is_one_loop_and_the_plate_starts_straight(records):
    for name in ('a', 'b'):
        assert len(records[name].zones.loops) == 7
    assert abs(records['a'].angle_deg[0]) < 0.2
    assert records['b'].angle_deg.min() == 0.0                 # (b): smallest angle is zero


def test_a_top_dead_zones_widen_with_bending(records):
    loops = records['a'].zones.loops
    bending = np.array([lp.theta_max_deg for lp in loops])
    top = widths(records['a'], 'top_width_kpa')
    order = np.argsort(bending)
    assert np.all(np.diff(top[order]) > 0), (bending, top)
    assert top.max() > 50.0 and top[order][0] < 0.2 * top.max()


def test_b_bottom_dead_zones_widen_as_bending_decreases_and_at_high_pressure(records):
    """paper Sec. II-B: in (b) the bottom zones grow as bending decreases; at highly pressurised
    states they also grow with bending, most of the loop becoming dead-zone."""
    loops = records['b'].zones.loops
    bottom = widths(records['b'], 'bottom_width_kpa')
    span = np.array([lp.p_max_kpa - lp.p_min_kpa for lp in loops])
    bending = np.array([lp.theta_min_deg for lp in loops])
    assert np.all(np.diff(bending) > 0)                         # later loops stay more bent
    assert bottom[0] > 2.0 * bottom[1]                          # least bending: widest
    fraction = bottom[1:5] / span[1:5]
    assert np.all(np.diff(fraction) > 0), fraction              # more bent: more of the loop


def test_loops_are_asymmetric(records):
    """The two ends of a loop differ: in the largest loops, and in how they change with size."""
    for name in ('a', 'b'):
        top = widths(records[name], 'top_width_kpa')
        bottom = widths(records[name], 'bottom_width_kpa')
        assert abs(top[0] - bottom[0]) > 0.25 * max(top[0], bottom[0]), (name, top, bottom)
    top = widths(records['a'], 'top_width_kpa')[:6]
    bottom = widths(records['a'], 'bottom_width_kpa')[:6]
    assert top.max() / top.min() > 5.0 and bottom.max() / bottom.min() < 1.5


def branch_angle(record, loop, pressures):
    """Angle on the falling branch of a loop of (a), interpolated at `pressures` (kPa)."""
    lp = record.zones.loops[loop]
    top = lp.start + int(np.argmax(record.p_kpa[lp.start:lp.stop + 1]))
    p = record.p_kpa[top:lp.stop + 1][::-1]
    th = record.angle_deg[top:lp.stop + 1][::-1]
    keep = np.concatenate([[True], np.diff(np.maximum.accumulate(p)) > 0])
    return np.interp(pressures, np.maximum.accumulate(p)[keep], th[keep])


def test_hysteresis_is_rate_independent(records):
    fast, slow = records['a'], records['a_slow']
    for loop in range(3):
        assert widths(slow, 'top_width_kpa')[loop] == pytest.approx(
            widths(fast, 'top_width_kpa')[loop], rel=0.08)
        p_max = min(fast.zones.loops[loop].p_max_kpa, slow.zones.loops[loop].p_max_kpa)
        pressures = np.linspace(80.0, p_max - 10.0, 50)
        diff = branch_angle(fast, loop, pressures) - branch_angle(slow, loop, pressures)
        assert np.max(np.abs(diff)) < 1.0                       # same loop at half the speed


def test_the_trends_margins_agree(records):
    """`hysteresis_trends` reads the trends that the tests above assert as positive margins."""
    found = hysteresis_trends.trends(*records['runs'])
    assert all(t.holds for t in found), found


def test_every_protocol_runs_on_one_actuator():
    """The same protocol twice in one batch: the angles differ by the sensor noise alone
    (0.05 deg per reading, so about 0.07 deg RMS between two runs), not by the +-2 % stiffness
    and friction of a per-run draw (0.28 deg RMS at this seed before the runs shared one)."""
    (a, _) = characterize.protocols(8.0, cycles=3)
    first, second = characterize.run_protocols((a, a), seed=0)
    diff = first.record.theta_deg - second.record.theta_deg
    assert abs(np.mean(diff)) < 0.03
    assert np.sqrt(np.mean(diff ** 2)) < 0.12


def test_records_are_open_loop_runs_of_the_pressure_wave(records):
    """PAM A follows its wave (the inner loop, within 10 % of the first amplitude once started),
    PAM B stays vented, and there is no reference angle."""
    a, b = records['a'].record, records['b'].record
    assert a.theta_d_deg is None and a.method is None and a.kp_amplification is None
    assert a.t_s[0] == 0.0 and a.t_s.size == round(7 * PERIOD_S / 0.002) + 1
    assert a.reference.period_s == PERIOD_S and a.reference.periods == 7
    assert np.all(np.isnan(a.p_ref_kpa[:, 1]))                  # B has no pressure reference
    assert np.all(a.valve_v[:, 1] == characterize.VENT_V)
    for rec in (a, b):
        assert np.max(np.abs(rec.p_kpa[:, 1])) < 5.0            # B at atmosphere, kPa gauge
        late = rec.t_s > 1.0
        assert np.max(np.abs(rec.p_kpa[late, 0] - rec.p_ref_kpa[late, 0])) < 0.1 * 420.0
    assert b.p_ref_kpa[0, 0] == characterize.PRESSURE_B_START_KPA
    assert 'after 5 s at 420 kPa' in b.time_origin


def test_cli_writes_csv_and_plots(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    characterize.add_arguments(parser)
    args = parser.parse_args(['--out', str(tmp_path), '--period-s', '4', '--cycles', '2',
                              '--decrement-kpa', '150', '--slow-factor', '1.5'])
    (tmp_path / 'trends.csv').write_text('an earlier run\'s\n')
    assert characterize.run(args) == 0
    with open(tmp_path / 'deadzones.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0].keys()) == characterize.CSV_COLUMNS
    assert sorted({(r['protocol'], float(r['period_s'])) for r in rows}) == [
        ('a', 4.0), ('a', 6.0), ('b', 4.0), ('b', 6.0)]
    assert all(float(r['top_width_kpa']) >= 0 and float(r['bottom_width_kpa']) >= 0 for r in rows)
    for name in ('loops_a.png', 'loops_b.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert not (tmp_path / 'trends.csv').exists()               # 2 loops: too few, and stale
    assert 'not checked (protocol (a) at 4 s has 2 loops' in capsys.readouterr().out


def test_cli_refuses_a_last_cycle_without_amplitude(tmp_path):
    parser = argparse.ArgumentParser()
    characterize.add_arguments(parser)
    args = parser.parse_args(['--out', str(tmp_path), '--cycles', '8', '--decrement-kpa', '60'])
    with pytest.raises(CommandError, match='last cycle'):
        characterize.run(args)
