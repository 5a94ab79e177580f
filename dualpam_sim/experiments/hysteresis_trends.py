"""The hysteresis trends of paper Sec. II-B as margins: does a twin show what the rig showed?

The paper's open-loop protocols (a) and (b) (`dualpam_sim.experiments.characterize`) on the real
actuator showed: in (a) the top dead-zones widen with bending; in (b) the bottom dead-zones widen
as bending decreases and, at highly pressurised states, take more of the loop the more it bends;
the loops are asymmetric; the hysteresis is rate-independent. `trends` reads each of them from
the runs of (a) and (b) at one cycle period and of (a) again at a slower one, as a `Trend`
whose margin is positive where it holds:

- ``a_top_widens``: (a)'s top widths sorted by the loop's largest angle: the smallest step up,
  the widest above 50 kPa and the narrowest below a fifth of the widest (kPa; the least of
  the three);
- ``b_bottom_widens_unbending``: (b)'s first (least bent) bottom width minus twice the next (kPa);
- ``b_bottom_share_grows``: the smallest step up of (b)'s bottom width as a share of the loop's
  pressure span, over loops 1-4 (-);
- ``a_ends_differ``, ``b_ends_differ``: the first (largest) loop's top and bottom widths apart
  by more than a quarter of the larger (kPa);
- ``a_ends_scale_apart``: over (a)'s first six loops, the top widths' max / min above 5 and the
  bottom widths' below 1.5 (natural log of the ratio, -; the lesser margin);
- ``rate_independent_widths``: the first three loops' top widths within 8 % at both periods (-);
- ``rate_independent_branches``: the first three loops' falling branches (angle against
  pressure, 80 kPa to 10 kPa below the lower top) within 1 deg at both periods (deg).

The thresholds are those the shipped twin is tested against at a 16 s cycle and at 32 s
(doc/experiments.md, "Trends of Sec. II-B").
"""
from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ['Trend', 'TREND_NAMES', 'trends', 'branch_angle_deg', 'describe']

#: The trends `trends` returns, in order.
TREND_NAMES = ('a_top_widens', 'b_bottom_widens_unbending', 'b_bottom_share_grows',
               'a_ends_differ', 'b_ends_differ', 'a_ends_scale_apart',
               'rate_independent_widths', 'rate_independent_branches')


@dataclass(frozen=True)
class Trend:
    """One trend of Sec. II-B: its `margin` (in `unit`, '-' if dimensionless) is > 0 where it
    holds."""

    name: str
    margin: float
    unit: str

    @property
    def holds(self) -> bool:
        """True where the twin shows the trend."""
        return bool(self.margin > 0)

    def margin_text(self) -> str:
        """The margin with its sign and unit, e.g. ``+13.4 kPa``."""
        return f'{self.margin:+.3g}' + ('' if self.unit == '-' else f' {self.unit}')


def _widths(run, key: str) -> np.ndarray:
    return np.array([getattr(lp, key) for lp in run.zones.loops])


def branch_angle_deg(run, loop: int, pressures_kpa: np.ndarray) -> np.ndarray:
    """Angle (deg) on the falling branch of `loop` of a protocol (a) run, at `pressures_kpa`
    (kPa gauge): from the loop's top down to its end, the pressure made monotone."""
    lp = run.zones.loops[loop]
    p_all, th_all = run.record.p_kpa[:, 0], run.record.theta_deg
    top = lp.start + int(np.argmax(p_all[lp.start:lp.stop + 1]))
    p = np.maximum.accumulate(p_all[top:lp.stop + 1][::-1])
    th = th_all[top:lp.stop + 1][::-1]
    keep = np.concatenate([[True], np.diff(p) > 0])
    return np.interp(pressures_kpa, p[keep], th[keep])


def _ends_differ(run) -> float:
    top, bottom = _widths(run, 'top_width_kpa')[0], _widths(run, 'bottom_width_kpa')[0]
    return abs(top - bottom) - 0.25 * max(top, bottom)


def _rate(fast, slow) -> tuple[float, float]:
    """(width margin, branch margin) of the first three loops at two periods."""
    width, branch = np.inf, np.inf
    tops_fast, tops_slow = _widths(fast, 'top_width_kpa'), _widths(slow, 'top_width_kpa')
    for loop in range(3):
        w_fast, w_slow = tops_fast[loop], tops_slow[loop]
        width = min(width, 0.08 - abs(w_slow - w_fast) / max(w_fast, 1e-9))
        p_max = min(fast.zones.loops[loop].p_max_kpa, slow.zones.loops[loop].p_max_kpa)
        pressures = np.linspace(80.0, p_max - 10.0, 50)
        gap = np.max(np.abs(branch_angle_deg(fast, loop, pressures)
                            - branch_angle_deg(slow, loop, pressures)))
        branch = min(branch, 1.0 - gap)
    return float(width), float(branch)


def trends(a, b, a_slow) -> list[Trend]:
    """The trends (`TREND_NAMES` order) of `characterize.ProtocolRun` s of protocol (a), (b)
    (7 loops each) and (a) at a slower period (at least 3 loops); all on one actuator."""
    for run, least in ((a, 7), (b, 7), (a_slow, 3)):
        if len(run.zones.loops) < least:
            raise ValueError(f'protocol ({run.protocol.name}) at {run.protocol.wave.period_s:g} '
                             f's has {len(run.zones.loops)} loops; the trends need {least}')
    bending = np.array([lp.theta_max_deg for lp in a.zones.loops])
    top_a, bottom_a = _widths(a, 'top_width_kpa'), _widths(a, 'bottom_width_kpa')
    top = top_a[np.argsort(bending)]
    a_top = min(np.min(np.diff(top)), top.max() - 50.0, 0.2 * top.max() - top[0])
    bottom_b = _widths(b, 'bottom_width_kpa')
    span_b = np.array([lp.p_max_kpa - lp.p_min_kpa for lp in b.zones.loops])
    share = bottom_b[1:5] / span_b[1:5]
    top6, bottom6 = top_a[:6], bottom_a[:6]
    scale = min(np.log(top6.max() / max(top6.min(), 1e-9)) - np.log(5.0),
                np.log(1.5) - np.log(bottom6.max() / max(bottom6.min(), 1e-9)))
    width, branch = _rate(a, a_slow)
    values = (a_top, bottom_b[0] - 2.0 * bottom_b[1], np.min(np.diff(share)),
              _ends_differ(a), _ends_differ(b), scale, width, branch)
    units = ('kPa', 'kPa', '-', 'kPa', 'kPa', '-', '-', 'deg')
    return [Trend(n, float(v), u) for n, v, u in zip(TREND_NAMES, values, units)]


def describe(found: Sequence[Trend]) -> str:
    """One line per trend: name, holds or fails, margin and unit."""
    return '\n'.join(f"{t.name:<26} {'holds' if t.holds else 'FAILS':<5} margin {t.margin_text()}"
                     for t in found)
