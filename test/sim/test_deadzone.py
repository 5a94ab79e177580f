"""Dead-zone detection (paper Sec. II-B) on synthetic loops whose dead-zones are known by
construction."""
import numpy as np
import pytest

from dualpam_sim.experiments.deadzone import detect_dead_zones, local_slope, turning_points


def triangle(levels, rate_kpa_per_s=20.0, dt=0.002):
    """A piecewise-linear pressure wave through ``levels`` (kPa) at a constant rate."""
    pieces = []
    for p0, p1 in zip(levels[:-1], levels[1:]):
        m = max(int(round(abs(p1 - p0) / rate_kpa_per_s / dt)), 1)
        pieces.append(np.linspace(p0, p1, m, endpoint=False))
    pieces.append(np.array([levels[-1]], dtype=float))
    return np.concatenate(pieces)


def play(x, r, y0=0.0):
    """Play (backlash) operator of half-width r: the output stays put while x moves 2r after a
    turn."""
    y = np.empty_like(x)
    prev = y0
    for i, v in enumerate(x):
        prev = min(max(prev, v - r), v + r)
        y[i] = prev
    return y


def tolerance(p_range, span_frac=0.05):
    """Stated tolerance: half the gradient window plus 1 kPa for the sampling and the window
    edge."""
    return 0.5 * span_frac * p_range + 1.0


def test_turning_points_of_a_clean_triangle_are_its_vertices():
    levels = [0, 300, 40, 260, 80, 220, 0]
    x = triangle(levels)
    turns = turning_points(x, 10.0)
    assert len(turns) == len(levels)
    np.testing.assert_allclose(x[turns], levels, atol=1e-9)


def test_turning_points_ignore_noise_below_the_swing():
    rng = np.random.default_rng(1)
    x = triangle([0, 300, 50, 250, 0])
    x = x + rng.normal(0, 0.5, x.size)
    turns = turning_points(x, 10.0)
    assert len(turns) == 5
    np.testing.assert_allclose(x[turns], [0, 300, 50, 250, 0], atol=3.0)


def test_local_slope_of_a_line_is_exact_and_a_single_pressure_is_nan():
    p = np.linspace(0, 100, 501)
    np.testing.assert_allclose(local_slope(p, 0.25 * p + 3, 5.0), 0.25, rtol=1e-9)
    assert np.isnan(local_slope(np.full(5, 7.0), np.arange(5.0), 5.0)).all()


def test_periodic_play_operator_gives_its_play_at_top_and_bottom():
    # Steady loops between 50 and 350 kPa; play 2r = 40 kPa, gain 0.15 deg/kPa.
    r = 20.0
    x = triangle([50, 350, 50, 350, 50, 350, 50])
    theta = 0.15 * play(x, r, y0=50 - r)
    res = detect_dead_zones(x, theta)
    assert len(res.loops) == 3
    for loop in res.loops:
        assert loop.rising_first
        assert loop.p_min_kpa == pytest.approx(50) and loop.p_max_kpa == pytest.approx(350)
        assert loop.top_width_kpa == pytest.approx(2 * r, abs=tolerance(300))
    # The first loop starts on the lower branch of the play (no turn before it); later ones
    # start right after a depressurisation->pressurisation turn and show the full play there.
    for loop in res.loops[1:]:
        assert loop.bottom_width_kpa == pytest.approx(2 * r, abs=tolerance(300))
        # A steady loop spans 0.15 deg/kPa * (300 - 2r) kPa of angle.
        assert loop.grad_ave_deg_per_kpa == pytest.approx(0.15 * (300 - 2 * r) / 300)
    assert res.loops[0].bottom_width_kpa == pytest.approx(0, abs=tolerance(300))


def test_widths_per_loop_follow_a_play_that_grows_with_pressure_level():
    # Protocol (a) in miniature: from rest, shrinking positive triangles. The play half-width
    # is chosen per loop: each branch is built explicitly, flat for w then linear.
    rng = np.random.default_rng(3)
    tops = [400.0, 320.0, 240.0, 160.0]
    w_top = [60.0, 45.0, 30.0, 15.0]      # widths that shrink with the loop's top pressure
    w_bot = [0.0, 20.0, 20.0, 20.0]
    p_parts, th_parts = [], []
    theta_now, p_now = 0.0, 0.0
    k = 0.1
    for top, wt, wb in zip(tops, w_top, w_bot):
        rise = triangle([p_now, top])
        th_rise = theta_now + k * np.clip(rise - p_now - wb, 0, None)
        theta_top = th_rise[-1]
        fall = triangle([top, 0.0])[1:]
        th_fall = theta_top - k * np.clip(top - fall - wt, 0, None)
        p_parts += [rise, fall]
        th_parts += [th_rise, th_fall]
        theta_now, p_now = th_fall[-1], 0.0
    p = np.concatenate(p_parts)
    theta = np.concatenate(th_parts)
    # Sensor-class noise: 0.05 deg on the angle, 0.2 kPa on the pressure.
    p_meas = p + rng.normal(0, 0.2, p.size)
    th_meas = theta + rng.normal(0, 0.05, p.size)
    res = detect_dead_zones(p_meas, th_meas)
    assert len(res.loops) == 4
    for loop, top, wt, wb in zip(res.loops, tops, w_top, w_bot):
        assert loop.p_max_kpa == pytest.approx(top, abs=1.0)
        assert loop.top_width_kpa == pytest.approx(wt, abs=tolerance(top))
        assert loop.bottom_width_kpa == pytest.approx(wb, abs=tolerance(top))
    widths = [loop.top_width_kpa for loop in res.loops]
    assert all(a > b for a, b in zip(widths, widths[1:]))
    # The per-sample mask agrees with the widths: zone samples exist at both ends.
    assert set(np.unique(res.zone)) == {-1, 0, 1}
    assert np.all(res.loop_of_sample[res.zone != 0] >= 0)


def test_protocol_b_loops_start_at_the_top():
    r = 15.0
    x = triangle([420, 120, 420, 200, 420])
    theta = 0.12 * play(x, r, y0=420 - r)
    res = detect_dead_zones(x, theta)
    assert [loop.rising_first for loop in res.loops] == [False, False]
    for loop in res.loops:
        assert loop.bottom_width_kpa == pytest.approx(
            2 * r, abs=tolerance(loop.p_max_kpa - loop.p_min_kpa))


def test_a_loop_without_flat_stretches_has_no_dead_zone():
    x = triangle([0, 300, 0, 300, 0])
    theta = 0.1 * x + 5 * np.sin(np.pi * x / 300)  # hysteresis-free, curved, never flat
    res = detect_dead_zones(x, theta)
    assert len(res.loops) == 2
    assert all(loop.top_width_kpa == 0 and loop.bottom_width_kpa == 0 for loop in res.loops)
    assert not res.zone.any()


def test_pressure_threshold_caps_a_zone_at_the_outer_band():
    # Play 2r = 150 kPa over a 300 kPa loop: flat for half the loop, but only the outer
    # (0.5 - p) * range = 90 kPa of it lies in the band the algorithm looks at.
    x = triangle([0, 300, 0, 300, 0, 300, 0])
    theta = 0.2 * play(x, 75.0, y0=-75.0)
    res = detect_dead_zones(x, theta, pressure_threshold=0.2)
    for loop in res.loops[1:]:
        assert loop.top_width_kpa == pytest.approx(0.3 * 300, abs=tolerance(300))
    wide = detect_dead_zones(x, theta, pressure_threshold=0.0)
    assert wide.loops[-1].top_width_kpa == pytest.approx(150, abs=tolerance(300))


def test_gradient_threshold_separates_shallow_from_steep_stretches():
    # After each top turn the angle falls with slope 0.2 * grad_ave-ish for 40 kPa: a
    # quasi-dead-zone for g = 0.3, not for g = 0.1.
    x = triangle([0, 300, 0, 300, 0])
    k = 0.1
    y = np.empty_like(x)
    y[0] = 0.0
    top = None
    for i in range(1, x.size):
        dx = x[i] - x[i - 1]
        if dx < 0 and top is None:
            top = x[i - 1]
        if dx > 0:
            top = None
        slope = 0.02 if (top is not None and top - x[i] < 40) else k
        y[i] = y[i - 1] + slope * dx
    g03 = detect_dead_zones(x, y, gradient_threshold=0.3)
    g01 = detect_dead_zones(x, y, gradient_threshold=0.1)
    assert g03.loops[1].top_width_kpa == pytest.approx(40, abs=tolerance(300))
    assert g01.loops[1].top_width_kpa == 0


def test_bad_input_is_refused_with_a_reason():
    with pytest.raises(ValueError, match='finite'):
        detect_dead_zones([0, np.nan, 1], [0, 1, 2])
    with pytest.raises(ValueError, match='one length'):
        detect_dead_zones([0, 1, 2], [0, 1])
    with pytest.raises(ValueError, match='min_swing'):
        turning_points([0, 1, 2], 0)
