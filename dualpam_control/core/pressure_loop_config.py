"""The pressure loop's parameters (`SPECS`) and the validated settings they build.

Pure, so tools and tests read the table without rclpy; the `pressure_loop` node declares it.
The inner PID gains are live (`GAIN_SPECS`, paper Sec. III, Table II); the valve range, start
pressure, reference delay and timeout, rate and mode are read-only (`FIXED_SPECS`).
Each descriptor range is one the core accepts at both ends
(`test/package/test_node_parameters.py` checks every bound): the valve ranges leave room for
valve_min_v < valve_centre_v < valve_max_v.
"""
from dataclasses import dataclass

from dualpam_control.core.pressure_loop import PressureLoopGains
from dualpam_drivers import rig
from dualpam_drivers.parameters import ParamSpec
from dualpam_drivers.topics import SIDES

__all__ = ['FIXED_SPECS', 'GAIN_SPECS', 'SPECS', 'PressureLoopConfig']

_PAPER = PressureLoopGains()

#: Live parameters: the inner PID gains.
GAIN_SPECS = (
    ParamSpec('p_v_per_kpa', _PAPER.p_v_per_kpa, 'Inner P gain, V/kPa', 0.0, 100.0),
    ParamSpec('i_v_per_kpa_s', _PAPER.i_v_per_kpa_s, 'Inner I gain, V/(kPa*s)', 0.0, 100.0),
    ParamSpec('d_v_s_per_kpa', _PAPER.d_v_s_per_kpa, 'Inner D gain, V*s/kPa', 0.0, 100.0),
)
#: Read-only parameters: side, valve range, reference timing, rate, mode.
FIXED_SPECS = (
    ParamSpec('side', 'a', 'Which PAM this loop drives', choices=SIDES, read_only=True),
    ParamSpec('valve_centre_v', rig.VALVE_CENTRE_V,
              'Valve command with the spool centred (ports closed), V', 1.0, 9.0,
              read_only=True),
    ParamSpec('valve_min_v', rig.VALVE_MIN_V, 'Lowest valve command, V (< valve_centre_v)',
              0.0, 5.0, read_only=True),
    ParamSpec('valve_max_v', rig.VALVE_MAX_V, 'Highest valve command, V (> valve_centre_v)',
              5.0, 10.0, read_only=True),
    ParamSpec('p_start_kpa', rig.P_START_A_KPA,
              'Pressure reference before the first P_d (delay 1), kPa gauge', -101.0, 1000.0,
              read_only=True),
    ParamSpec('reference_delay_samples', 1,
              'Answer sample k with the P_d of sample k - this, samples', 0, 1, read_only=True),
    ParamSpec('reference_timeout_samples', 5,
              'Stop answering when no new P_d came for this many samples, samples',
              1, 100000, read_only=True),
    ParamSpec('atmospheric_pressure_pa', rig.P_ATM_PA,
              'Atmospheric pressure subtracted from FluidPressure, Pa', 50000.0, 120000.0,
              read_only=True),
    ParamSpec('sample_rate_hz', rig.SAMPLE_RATE_HZ,
              'Sample rate; the PID uses its period as dt, Hz',
              1.0, 10000.0, read_only=True),
    ParamSpec('lockstep', False, 'Lockstep: wait for the exact P_d (reliable QoS)',
              read_only=True),
    ParamSpec('hold_while_disarmed', False,
              'Hold at the start until /daq_driver/arming_state says armed (the real rig: '
              'no wind-up against the vented plate); false: never subscribe to it (the '
              'simulated graph has no arming)', read_only=True),
)
SPECS = GAIN_SPECS + FIXED_SPECS


@dataclass(frozen=True)
class PressureLoopConfig:
    """Validated settings: the core's `PressureLoopGains` plus the read-only rest.

    Volts in V, pressures in kPa gauge, `p_atm_pa` in Pa, `sample_period_s` in s, `delay` and
    `timeout_samples` in samples.
    """

    gains: PressureLoopGains
    side: str
    centre_v: float
    v_min: float
    v_max: float
    p_start_kpa: float
    delay: int
    timeout_samples: int
    p_atm_pa: float
    sample_period_s: float
    lockstep: bool
    hold_while_disarmed: bool

    @classmethod
    def from_values(cls, v: dict) -> 'PressureLoopConfig':
        """Build from ``{name: value}`` of `SPECS`; ValueError/TypeError with the reason."""
        gains = PressureLoopGains(v['p_v_per_kpa'], v['i_v_per_kpa_s'], v['d_v_s_per_kpa'])
        if not v['valve_min_v'] < v['valve_centre_v'] < v['valve_max_v']:
            raise ValueError('need valve_min_v < valve_centre_v < valve_max_v')
        return cls(gains, v['side'], v['valve_centre_v'], v['valve_min_v'], v['valve_max_v'],
                   v['p_start_kpa'], v['reference_delay_samples'],
                   v['reference_timeout_samples'], v['atmospheric_pressure_pa'],
                   1.0 / v['sample_rate_hz'], v['lockstep'],
                   v['hold_while_disarmed'])
