"""The position loop's parameters (`SPECS`) and the validated settings they build.

Pure, so tools and tests read the table without rclpy; the `position_loop` node declares it.
The gains and the method are live (`GAIN_SPECS`, paper Sec. III, Tables I-II, side A's signs:
side B mirrors them inside the core), and so are the bounds of the adaptive law (`BOUNDS_SPECS`,
beyond the paper, `dualpam_control.core.gain_bounds`; ``paper_exact: true`` turns them off); the
side, pressure limits, start pressure, rate and mode are read-only (`FIXED_SPECS`).  A set of
values is validated together: e.g. a leak threshold must lie below the guard's limit.

Each descriptor range is one the core accepts at both ends
(`test/package/test_node_parameters.py` checks every bound): where the core needs a value > 0
(K_P(0), b1, b2, c1, c2, Theta) the range starts at `SMALLEST_POSITIVE` (1e-6 in the parameter's
unit; Theta at 1 deg), and the pressure limits' ranges leave room for p_min_kpa < p_max_kpa.
"""
from dataclasses import dataclass

from dualpam_control.core.adaptive_gain import AdaptiveGainParams
from dualpam_control.core.compensator import CompensatorConfig, Method
from dualpam_control.core.gain_bounds import GainBounds
from dualpam_control.core.outer_loop import OuterGains, PressureLimits
from dualpam_control.core.pseudo_diff import DEFAULT_TAU_S
from dualpam_drivers import rig
from dualpam_drivers.parameters import ParamSpec
from dualpam_drivers.topics import SIDES

__all__ = ['BOUNDS_SPECS', 'FIXED_SPECS', 'GAIN_SPECS', 'SMALLEST_POSITIVE', 'SPECS',
           'PositionLoopConfig']

_PAPER_OUTER = OuterGains()
_PAPER_AG = AdaptiveGainParams()
_BOUNDS = GainBounds()
#: Lowest value offered for a parameter the core needs > 0, in the parameter's unit.
SMALLEST_POSITIVE = 1e-6

#: Live parameters (paper Sec. III, Tables I-II, side A's signs).
GAIN_SPECS = (
    ParamSpec('method', Method.PID_AF.value, 'Compensation method',
              choices=tuple(m.value for m in Method)),
    ParamSpec('kp0_kpa_per_deg', _PAPER_OUTER.kp0_kpa_per_deg,
              'Outer P gain K_P(0), kPa/deg (added to P_d every sample)', SMALLEST_POSITIVE,
              100.0),
    ParamSpec('ki_kpa_per_deg_s', _PAPER_OUTER.ki_kpa_per_deg_s,
              'Outer I gain, kPa/(deg*s)', 0.0, 100.0),
    ParamSpec('kd_kpa_s_per_deg', _PAPER_OUTER.kd_kpa_s_per_deg,
              'Outer D gain, kPa*s/deg', 0.0, 100.0),
    ParamSpec('kff_kpa_s_per_deg', _PAPER_OUTER.kff_kpa_s_per_deg,
              'Feedforward gain K_ff on d1 of the reference, kPa*s/deg', 0.0, 100.0),
    ParamSpec('m1_kpa_per_deg_s', _PAPER_AG.m1_kpa_per_deg_s,
              'Adaptive law M1 (M1*), kPa/(deg*s)', 0.0, 100.0),
    ParamSpec('b1_deg_per_s', _PAPER_AG.b1_deg_per_s, 'Adaptive law b1, deg/s',
              SMALLEST_POSITIVE, 1e6),
    ParamSpec('c1_deg_per_s2', _PAPER_AG.c1_deg_per_s2, 'Adaptive law c1, deg/s^2',
              SMALLEST_POSITIVE, 1e9),
    ParamSpec('m2_kpa_per_deg_s', _PAPER_AG.m2_kpa_per_deg_s,
              'Adaptive law M2 (M2*), kPa/(deg*s)', 0.0, 100.0),
    ParamSpec('b2_deg_per_s', _PAPER_AG.b2_deg_per_s, 'Adaptive law b2, deg/s',
              SMALLEST_POSITIVE, 1e6),
    ParamSpec('c2_deg_per_s2', _PAPER_AG.c2_deg_per_s2, 'Adaptive law c2, deg/s^2',
              SMALLEST_POSITIVE, 1e9),
    ParamSpec('theta_range_deg', _PAPER_AG.theta_range_deg,
              'Reference range Theta of the adaptive law, deg', 1.0, 360.0),
    ParamSpec('mu', _PAPER_AG.mu, 'Adaptive law mu, 1', 0.0, 100.0),
    ParamSpec('pseudo_diff_tau_s', DEFAULT_TAU_S,
              'Filter constant of the pseudo-differentiator, s', 0.0, 10.0),
)
#: Live bounds of the adaptive law (beyond the paper; the defaults of `GainBounds`).
BOUNDS_SPECS = (
    ParamSpec('paper_exact', _BOUNDS.paper_exact,
              "True: the paper's adaptive law exactly, without the bounds below"),
    ParamSpec('kp_max_ratio', _BOUNDS.kp_max_ratio, 'Ceiling on K_P(k)/K_P(0), 1', 1.0, 1000.0),
    ParamSpec('leak_tau_s', _BOUNDS.leak_tau_s,
              'Time constant of the leak of K_P toward K_P(0) on quiet references, s',
              1e-3, 1e4),
    ParamSpec('leak_d1_deg_per_s', _BOUNDS.leak_d1_deg_per_s,
              'Leak while |d1| is below this, deg/s (< guard_d1_deg_per_s)',
              SMALLEST_POSITIVE, 1e5),
    ParamSpec('leak_d2_deg_per_s2', _BOUNDS.leak_d2_deg_per_s2,
              'Leak while |d2| is below this, deg/s^2 (< guard_d2_deg_per_s2)',
              SMALLEST_POSITIVE, 1e8),
    ParamSpec('guard_d1_deg_per_s', _BOUNDS.guard_d1_deg_per_s,
              'Step guard: limit on the |d1| the adaptive law sees, deg/s', 1e-3, 1e6),
    ParamSpec('guard_d2_deg_per_s2', _BOUNDS.guard_d2_deg_per_s2,
              'Step guard: limit on the |d2| the adaptive law sees, deg/s^2', 1e-3, 1e9),
)
#: Read-only parameters: side, hardware limits, rates, mode.
FIXED_SPECS = (
    ParamSpec('side', 'a', 'Which PAM this loop drives (b mirrors a)', choices=SIDES,
              read_only=True),
    ParamSpec('p_min_kpa', rig.P_MIN_KPA, 'Lowest pressure reference, kPa gauge (< p_max_kpa)',
              -101.0, 900.0, read_only=True),
    ParamSpec('p_max_kpa', rig.P_MAX_KPA, 'Highest pressure reference, kPa gauge',
              0.0, 1000.0, read_only=True),
    ParamSpec('p_start_kpa', rig.P_START_A_KPA,
              'Pressure reference at start, kPa gauge (within p_min_kpa .. p_max_kpa)',
              -101.0, 1000.0, read_only=True),
    ParamSpec('atmospheric_pressure_pa', rig.P_ATM_PA,
              'Atmospheric pressure added for FluidPressure, Pa', 50000.0, 120000.0,
              read_only=True),
    ParamSpec('sample_rate_hz', rig.SAMPLE_RATE_HZ,
              'Sample rate, Hz (the adaptive law accumulates per sample: keep 500)',
              1.0, 10000.0, read_only=True),
    ParamSpec('lockstep', False, 'Lockstep simulation (reliable QoS)', read_only=True),
    ParamSpec('hold_while_disarmed', False,
              'Hold at the start until /daq_driver/arming_state says armed (the real rig: '
              'no wind-up against the vented plate); false: never subscribe to it (the '
              'simulated graph has no arming)', read_only=True),
)
SPECS = GAIN_SPECS + BOUNDS_SPECS + FIXED_SPECS


@dataclass(frozen=True)
class PositionLoopConfig:
    """Validated settings: the core's `CompensatorConfig` plus the read-only rest.

    Pressures in kPa gauge, `p_atm_pa` in Pa, `sample_period_s` in s.
    """

    compensator: CompensatorConfig
    side: str
    limits: PressureLimits
    p_start_kpa: float
    p_atm_pa: float
    sample_period_s: float
    lockstep: bool
    hold_while_disarmed: bool

    @classmethod
    def from_values(cls, v: dict) -> 'PositionLoopConfig':
        """Build from ``{name: value}`` of `SPECS`; ValueError/TypeError with the reason."""
        comp = CompensatorConfig(
            method=v['method'],
            outer=OuterGains(v['kp0_kpa_per_deg'], v['ki_kpa_per_deg_s'],
                             v['kd_kpa_s_per_deg'], v['kff_kpa_s_per_deg']),
            adaptive=AdaptiveGainParams(v['m1_kpa_per_deg_s'], v['b1_deg_per_s'],
                                        v['c1_deg_per_s2'], v['m2_kpa_per_deg_s'],
                                        v['b2_deg_per_s'], v['c2_deg_per_s2'],
                                        v['theta_range_deg'], v['mu'], GainBounds(
                                            v['paper_exact'], v['kp_max_ratio'],
                                            v['leak_tau_s'], v['leak_d1_deg_per_s'],
                                            v['leak_d2_deg_per_s2'], v['guard_d1_deg_per_s'],
                                            v['guard_d2_deg_per_s2'])),
            pseudo_diff_tau_s=v['pseudo_diff_tau_s'])
        limits = PressureLimits(v['p_min_kpa'], v['p_max_kpa'])
        if not limits.p_min_kpa <= v['p_start_kpa'] <= limits.p_max_kpa:
            raise ValueError('p_start_kpa must lie within [p_min_kpa, p_max_kpa]')
        return cls(comp, v['side'], limits, v['p_start_kpa'], v['atmospheric_pressure_pa'],
                   1.0 / v['sample_rate_hz'], v['lockstep'],
                   v['hold_while_disarmed'])
