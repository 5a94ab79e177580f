"""The DAQ driver's parameters (`SPECS`) and the validated settings they build (`DriverConfig`).

Pure, so tools and tests read the table without rclpy; the `daq_driver` node declares it.
Every parameter is read-only: they are the rig's limits and wiring, and the watchdog's bounds,
which protect the hardware.

The watchdog's defaults (doc/graph.md, "Safety: the driver"): 10 samples and 20 ms, one bound
in both units at 500 Hz.  A valve held fully open for 20 ms raises its PAM's pressure by at
most about 175 kPa and the angle by under 1 deg on the simulated plant (the spool and the
chamber lag), against 300-380 kPa and 8-17 deg after 40 ms.  And 20 ms is ten sample
periods: in a minute of normal running on a loaded 2-core machine it tripped once, for a real
59 ms gap in the plant's samples.
"""
from dataclasses import dataclass

from dualpam_drivers import rig
from dualpam_drivers.parameters import ParamSpec

__all__ = ['BACKENDS', 'CHECKS_PER_TIMEOUT', 'SPECS', 'DriverConfig']

#: DAQ backends the driver knows.
BACKENDS = ('sim', 'contec')
#: Clock checks of the watchdog per sample timeout (5 ms for 20 ms: ~1 % of a core).
CHECKS_PER_TIMEOUT = 4

SPECS = (
    ParamSpec('sample_rate_hz', rig.SAMPLE_RATE_HZ, 'Sample rate of the rig, Hz (the paper: 500)',
              1.0, 10000.0, read_only=True),
    ParamSpec('lockstep', False, 'Lockstep simulation (reliable QoS, plant waits for answers)',
              read_only=True),
    ParamSpec('backend', 'sim',
              'DAQ backend: sim (the plant node over topics) or contec (the real rig, rig.* '
              'parameters of config/rig.yaml)', choices=BACKENDS, read_only=True),
    ParamSpec('watchdog_samples', 10,
              "Vent both PAMs when a side's newest valve command answers a sample more than "
              'this many samples old, samples', 1, 100000, read_only=True),
    ParamSpec('watchdog_timeout_ms', 20.0,
              'Vent both PAMs when no new sample arrived for this long (steady clock, checked '
              'on a timer; real time only, in lockstep the plant is the clock), ms; at least '
              'two sample periods', 0.2, 10000.0, read_only=True),
    ParamSpec('valve_min_v', 0.0, 'Lowest valve command written, V (AO board: 0 V)',
              0.0, 10.0, read_only=True),
    ParamSpec('valve_max_v', 10.0, 'Highest valve command written, V (AO board: 10 V)',
              0.0, 10.0, read_only=True),
    ParamSpec('vent_v', 0.0, 'Valve command that vents a PAM (full exhaust), V',
              0.0, 10.0, read_only=True),
    ParamSpec('atmospheric_pressure_pa', rig.P_ATM_PA,
              'Atmospheric pressure added to gauge readings for FluidPressure, Pa',
              50000.0, 120000.0, read_only=True),
    ParamSpec('pressure_sensor_min_v', 0.5,
              'Pressure-sensor voltage below which a sample is rejected (sensor fault), V',
              -10.0, 10.0, read_only=True),
    ParamSpec('pressure_sensor_max_v', 5.5,
              'Pressure-sensor voltage above which a sample is rejected (sensor fault), V',
              -10.0, 10.0, read_only=True),
    ParamSpec('angle_min_deg', -120.0, 'Angles below this are rejected (sensor fault), deg',
              -180.0, 180.0, read_only=True),
    ParamSpec('angle_max_deg', 120.0, 'Angles above this are rejected (sensor fault), deg',
              -180.0, 180.0, read_only=True),
    ParamSpec('joint_name', 'bend', 'Joint name of the bending angle in /joint_states',
              read_only=True),
    ParamSpec('statistics_skip_samples', 0,
              'Answered samples left out of the latency statistics (start-up), samples',
              0, 10 ** 9, read_only=True),
)


@dataclass(frozen=True)
class DriverConfig:
    """Validated driver settings (see `SPECS` for units); `sample_period_ns` in ns."""

    sample_period_ns: int
    lockstep: bool
    backend: str
    watchdog_samples: int
    watchdog_timeout_ns: int
    valve_min_v: float
    valve_max_v: float
    vent_v: float
    p_atm_pa: float
    pressure_sensor_min_v: float
    pressure_sensor_max_v: float
    angle_min_deg: float
    angle_max_deg: float
    joint_name: str
    statistics_skip_samples: int

    @classmethod
    def from_values(cls, v: dict) -> 'DriverConfig':
        """Build from ``{name: value}`` of `SPECS`; ValueError for an inconsistent set."""
        if not v['valve_min_v'] < v['valve_max_v']:
            raise ValueError('valve_min_v must be < valve_max_v')
        if not v['valve_min_v'] <= v['vent_v'] <= v['valve_max_v']:
            raise ValueError('vent_v must lie within [valve_min_v, valve_max_v]')
        if not v['pressure_sensor_min_v'] < v['pressure_sensor_max_v']:
            raise ValueError('pressure_sensor_min_v must be < pressure_sensor_max_v')
        if not v['angle_min_deg'] < v['angle_max_deg']:
            raise ValueError('angle_min_deg must be < angle_max_deg')
        if v['backend'] == 'contec' and v['lockstep']:
            raise ValueError('lockstep needs the simulated plant: backend contec runs in '
                             'real time')
        period_ns = int(round(1e9 / v['sample_rate_hz']))
        timeout_ns = int(round(v['watchdog_timeout_ms'] * 1e6))
        if timeout_ns < 2 * period_ns:
            raise ValueError(f"watchdog_timeout_ms must be at least two sample periods "
                             f"({2e-6 * period_ns:g} ms at {v['sample_rate_hz']:g} Hz), got "
                             f"{v['watchdog_timeout_ms']:g}")
        return cls(period_ns, v['lockstep'], v['backend'], v['watchdog_samples'], timeout_ns,
                   v['valve_min_v'], v['valve_max_v'], v['vent_v'],
                   v['atmospheric_pressure_pa'], v['pressure_sensor_min_v'],
                   v['pressure_sensor_max_v'], v['angle_min_deg'], v['angle_max_deg'],
                   v['joint_name'], v['statistics_skip_samples'])

    @property
    def sample_period_s(self) -> float:
        """Sample period, s."""
        return self.sample_period_ns * 1e-9

    @property
    def watchdog_check_period_ns(self) -> int:
        """Period of the watchdog's clock check, ns: a quarter of its sample timeout, so a
        silent sample stream is vented within 1.25 timeouts of its last sample (1.5 when a
        check came late and left the verdict to the next one)."""
        return max(self.watchdog_timeout_ns // CHECKS_PER_TIMEOUT, 1)
