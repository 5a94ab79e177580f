"""Reference generators: values by hand, vectorisation, determinism, CSV errors."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.core.references import (
    Compound,
    Repeated,
    ShrinkingTriangle,
    Sinusoid,
    TableReference,
    repeated,
)
from dualpam_control.evaluation.metrics import central_periods_mask


def test_sinusoid_values_duration_and_hold():
    ref = Sinusoid(center_deg=30.0, amplitude_deg=20.0, period_s=8.0, cycles=7)
    assert ref.duration_s == 56.0 and ref.period_s == 8.0
    assert_allclose(ref.value(np.array([0.0, 2.0, 4.0, 6.0, 8.0])), [30, 50, 30, 10, 30],
                    atol=1e-12)
    assert_allclose(ref.value([-1.0, 60.0]), [30.0, 30.0], atol=1e-12)   # holds outside
    assert ref.value(np.zeros((2, 3))).shape == (2, 3)
    # peak slope: 2 pi A / P = 15.7 deg/s (paper Sec. III)
    slope = (ref.value(0.001) - ref.value(-0.0)) / 0.001
    assert slope == pytest.approx(2 * math.pi * 20 / 8, rel=1e-3)


@pytest.mark.parametrize('kwargs, match', [
    ({'period_s': 0.0}, r'period_s \[s\]'), ({'cycles': 0}, 'cycles'),
    ({'cycles': 2.5}, 'cycles'), ({'amplitude_deg': -1.0}, 'amplitude_deg'),
    ({'center_deg': math.nan}, 'center_deg')])
def test_sinusoid_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Sinusoid(**kwargs)


def test_shrinking_triangle_protocol_a_by_hand():
    # from 0 kPa, 400 kPa first, 60 kPa less each cycle, 20 s per cycle
    ref = ShrinkingTriangle(start=0.0, first_amplitude=400.0, period_s=20.0, cycles=5,
                            decrement=60.0)
    assert ref.amplitudes == (400.0, 340.0, 280.0, 220.0, 160.0)
    assert ref.duration_s == 100.0
    t = np.array([0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 90.0, 100.0, 150.0])
    assert_allclose(ref.value(t), [0, 200, 400, 200, 0, 340, 160, 0, 0])


def test_shrinking_triangle_protocol_b_downward_with_ratio():
    ref = ShrinkingTriangle(start=420.0, first_amplitude=400.0, period_s=10.0, cycles=3,
                            ratio=0.5, sign=-1)
    assert ref.amplitudes == (400.0, 200.0, 100.0)
    assert_allclose(ref.value([0.0, 5.0, 15.0, 25.0, 30.0]), [420, 20, 220, 320, 420])


@pytest.mark.parametrize('kwargs, match', [
    ({'decrement': 100.0}, 'last cycle'), ({'decrement': 10.0, 'ratio': 0.5}, 'either'),
    ({'sign': 2}, 'sign'), ({'ratio': 1.5}, 'ratio'), ({'first_amplitude': 0.0}, 'first_ampl')])
def test_shrinking_triangle_validation(kwargs, match):
    base = dict(start=0.0, first_amplitude=400.0, period_s=20.0, cycles=5)
    with pytest.raises(ValueError, match=match):
        ShrinkingTriangle(**{**base, **kwargs})


def test_compound_is_deterministic_bounded_smooth_and_irregular():
    ref = Compound(duration_s=60.0, seed=4)
    t = np.arange(0.0, 60.0, 0.002)
    v = ref.value(t)
    assert_allclose(v, Compound(duration_s=60.0, seed=4).value(t))       # same seed
    assert not np.allclose(v, Compound(duration_s=60.0, seed=5).value(t))
    assert v.min() >= 5.0 and v.max() <= 55.0
    assert v.max() - v.min() > 25.0                                        # uses the range
    rate = np.diff(v) / 0.002
    assert np.abs(rate).max() < 30.0 + 18.8 + 9.5   # moves + ripple + taper (docstring)
    assert np.abs(np.diff(rate)).max() * 500 < 2000.0                    # no kinks (deg/s^2)
    reversals = np.count_nonzero(np.diff(np.sign(rate[np.abs(rate) > 1.0])))
    assert reversals > 60                                  # frequent changes: > 1 per second
    assert ref.period_s is None and ref.duration_s == 60.0


def test_compound_repeats_seamlessly():
    one = Compound(duration_s=20.0, seed=1)
    three = repeated(one, 3)
    assert isinstance(three, Repeated)
    assert three.duration_s == 60.0 and three.period_s == 20.0
    t = np.linspace(0.0, 20.0, 1001)
    assert_allclose(three.value(t + 20.0), one.value(t), atol=1e-12)
    assert_allclose(three.value(t + 40.0), one.value(t), atol=1e-12)
    across = three.value(np.array([19.998, 20.0, 20.002]))
    assert np.abs(np.diff(across)).max() < 1e-3               # zero slope at the seam
    mask = central_periods_mask(np.arange(30000) * 0.002, three.period_s, 3, 1)
    assert mask.sum() == 10000                                 # the middle play only


def write(tmp_path, text):
    path = tmp_path / 'ref.csv'
    path.write_text(text)
    return path


def test_table_from_csv_interpolates(tmp_path):
    path = write(tmp_path, '# demo\ntime_s,angle_deg,note\n0,0,a\n\n1,10,b\n3,30,c\n')
    ref = TableReference.from_csv(path)
    assert ref.duration_s == 3.0 and ref.period_s is None
    assert_allclose(ref.value([0.0, 0.5, 2.0, 5.0, -1.0]), [0.0, 5.0, 20.0, 30.0, 0.0])
    assert str(path) in ref.source


@pytest.mark.parametrize('text, where', [
    ('time,angle_deg\n0,1\n1,2\n', 'line 1'),
    ('time_s,angle_deg\n0,1\n1,abc\n', 'line 3'),
    ('time_s,angle_deg\n0,1\n1,nan\n', 'line 3'),
    ('time_s,angle_deg\n0,1\n1,2\n1,3\n', 'line 4'),
    ('time_s,angle_deg\n0,1\n2,2\n1,3\n', 'line 4'),
    ('time_s,angle_deg\n-1,1\n2,2\n', 'line 2'),
    ('time_s,angle_deg\n0,1\n1\n', 'line 3'),
    ('time_s,angle_deg\n0,1\n', 'at least 2'),
    ('', 'empty'),
])
def test_table_from_csv_malformed_names_file_and_line(tmp_path, text, where):
    path = write(tmp_path, text)
    with pytest.raises(ValueError) as info:
        TableReference.from_csv(path)
    assert str(path) in str(info.value) and where in str(info.value)


def test_table_other_columns_and_direct_construction():
    ref = TableReference([0.0, 10.0], [0.0, 400.0])
    assert ref.value(2.5) == pytest.approx(100.0)
    with pytest.raises(ValueError, match='increasing'):
        TableReference([0.0, 0.0], [1.0, 2.0])
    with pytest.raises(ValueError, match='at least 2'):
        TableReference([0.0], [1.0])


def test_table_pressure_column(tmp_path):
    path = write(tmp_path, 'time_s,p_kpa\n0,0\n2,100\n')
    ref = TableReference.from_csv(path, value_column='p_kpa')
    assert ref.value(1.0) == pytest.approx(50.0)


def test_repeated_validation():
    with pytest.raises(ValueError, match='times'):
        repeated(Sinusoid(), 0)
