"""The compound references against hand-worked values, and the property that lets them be played
three times in a row: each play ends where (and, but for the kinks of ramps and steps, as) the
next one starts."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.core.compound_references import (
    COMPOUND_REFERENCES,
    PLAYS,
    Chirp,
    RampHold,
    Steps,
    SumOfSines,
    played,
)
from dualpam_control.evaluation.reference_info import describe_reference


def test_ramp_hold_knots_by_hand():
    # 30 held 1 s, 30 -> 50 at 10 deg/s (2 s), 50 held 1 s, 50 -> 30 (2 s): 6 s.
    ref = RampHold((30.0, 50.0), rate_deg_per_s=10.0, hold_s=1.0)
    assert ref.duration_s == pytest.approx(6.0)
    assert_allclose(ref.value([0.0, 0.5, 1.0, 2.0, 3.0, 3.5, 4.0, 5.5, 6.0, 9.0]),
                    [30, 30, 30, 40, 50, 50, 50, 35, 30, 30])
    assert ref.bounds == (30.0, 50.0)


def test_steps_by_hand():
    ref = Steps((30.0, 45.0, 15.0), hold_s=2.0)
    assert ref.duration_s == 6.0
    assert_allclose(ref.value([0.0, 1.99, 2.0, 4.5, 5.99, 6.0, 7.0]),
                    [30, 30, 45, 15, 15, 30, 30])
    assert float(ref.value(3.0)) == 45.0                     # scalars too


def test_chirp_sweeps_from_f0_to_f1_and_ends_at_the_centre():
    ref = Chirp(center_deg=30.0, amplitude_deg=10.0, f_start_hz=0.1, f_end_hz=0.3, cycles=4)
    assert ref.duration_s == pytest.approx(2 * 4 / 0.4)     # 20 s
    t = np.linspace(0.0, ref.duration_s, 200001)
    x = ref.value(t)
    # Crossing j of the centre is at phase j/2: 0.1 t + 0.005 t^2 = j/2, so
    # t_j = (-0.1 + sqrt(0.01 + 0.01 j)) / 0.01, j = 1 .. 8 (4 whole cycles, the last at 20 s).
    crossings = t[np.flatnonzero(np.diff(np.sign(x - 30.0 + 1e-12)))]
    expected = [(-0.1 + math.sqrt(0.01 + 0.01 * j)) / 0.01 for j in range(1, 9)]
    assert_allclose(crossings, expected, atol=2e-4)
    # so the half-cycles shrink from 1 / (2 * 0.1) toward 1 / (2 * 0.3) s
    assert expected[0] == pytest.approx(4.142, abs=1e-3) and expected[-2] == pytest.approx(18.284,
                                                                                        abs=1e-3)
    assert float(ref.value(ref.duration_s)) == pytest.approx(30.0, abs=1e-9)
    assert x.min() >= 20.0 - 1e-9 and x.max() <= 40.0 + 1e-9


def test_sum_of_sines_by_hand_and_periodic():
    ref = SumOfSines(center_deg=30.0, duration=10.0, harmonics=(1, 3), amplitudes_deg=(5.0, 2.0))
    t = 10.0 / 12                                          # 2 pi n t / D = pi/6, pi/2
    assert float(ref.value(t)) == pytest.approx(30.0 + 5.0 * 0.5 + 2.0 * 1.0)
    assert ref.period_s == 10.0 and ref.bounds == (23.0, 37.0)
    assert float(ref.value(10.0)) == pytest.approx(30.0, abs=1e-12)


@pytest.mark.parametrize('name', list(COMPOUND_REFERENCES))
def test_each_default_plays_three_times_without_a_jump_between_plays(name):
    ref = COMPOUND_REFERENCES[name]
    three = played(ref)
    assert PLAYS == 3 and three.duration_s == pytest.approx(3 * ref.duration_s)
    d = ref.duration_s
    start = float(ref.value(0.0))
    for k in (1, 2):
        before, after = three.value([k * d - 1e-6, k * d])
        if name == 'steps':
            before = float(ref.value(d))                     # a play ends on its first level
        assert before == pytest.approx(start, abs=1e-3) and after == pytest.approx(start)
    low, high = ref.bounds
    x = three.value(np.linspace(0.0, three.duration_s, 20001))
    assert low - 1e-9 <= x.min() and x.max() <= high + 1e-9
    info = describe_reference(three)
    assert (info.period_s, info.periods) == (pytest.approx(d), 3)  # the middle play is scored


@pytest.mark.parametrize('make, message', [
    (lambda: RampHold((30.0,)), 'RampHold.levels_deg must have at least 2 levels'),
    (lambda: RampHold(rate_deg_per_s=0.0), 'RampHold.rate_deg_per_s [deg/s] must be > 0.0'),
    (lambda: Steps((30.0, math.nan)), 'Steps.levels_deg[1] [deg] must be finite'),
    (lambda: Chirp(cycles=0), 'Chirp.cycles must be an integer >= 1'),
    (lambda: Chirp(f_end_hz=-1.0), 'Chirp.f_end_hz [Hz] must be > 0.0'),
    (lambda: SumOfSines(harmonics=(1, 2)), 'must be non-empty and of equal length'),
    (lambda: SumOfSines(harmonics=(1, 0, 2, 3)), 'SumOfSines.harmonics[1] must be an integer'),
])
def test_bad_parameters_are_refused_with_a_reason(make, message):
    with pytest.raises(ValueError, match=message.replace('[', r'\[').replace(']', r'\]')
                       .replace('.', r'\.')):
        make()
