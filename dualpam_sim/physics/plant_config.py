"""The plant node's parameters (`SPECS`) and the validated settings they build (`PlantConfig`).

How the simulated plant is sampled and stepped: rate, seed, lockstep timing, run length and
start condition, and which plant parameter file gives its physics (`PlantParams`, default the
built-in calibrated twin).  Pure, so tools and tests read the table without rclpy; the `plant`
node declares it.
"""
from dataclasses import dataclass, replace

from dualpam_drivers import rig
from dualpam_drivers.errors import CommandError
from dualpam_drivers.parameters import ParamSpec
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import load_plant_params

__all__ = ['SEED_MAX', 'SPECS', 'PlantConfig']

#: Highest plant seed (and repeat index): the largest ROS 2 integer parameter a 32-bit
#: signed value holds.
SEED_MAX = 2 ** 31 - 1

SPECS = (
    ParamSpec('sample_rate_hz', rig.SAMPLE_RATE_HZ,
              'Sample rate of the simulated DAQ, Hz (the paper: 500)',
              1.0, 10000.0, read_only=True),
    ParamSpec('seed', 0, 'Seed of plant variations and sensor noise', 0, SEED_MAX,
              read_only=True),
    ParamSpec('repeat', 0, 'Repeat index: the plant draws from default_rng([seed, repeat]), '
              'as run `repeat` of dualpam_sim.experiments.closed_loop does', 0, SEED_MAX,
              read_only=True),
    ParamSpec('lockstep', False, 'Lockstep: publish /clock, step only when answered',
              read_only=True),
    ParamSpec('lockstep_retry_s', 0.2,
              'Lockstep: repeat an unanswered sample after this wall time, s', 0.001, 60.0),
    ParamSpec('lockstep_timeout_s', 2.0,
              'Lockstep: step with held valve volts after this wall time unanswered, s',
              0.01, 600.0),
    ParamSpec('duration_s', 0.0, 'Stop after this many seconds of samples (0: never), s',
              0.0, 1e7, read_only=True),
    ParamSpec('start_subscribers', 0, 'Hold the first sample until /plant/analog_inputs has '
              'this many subscriptions (the driver, a recorder), then wait start_delay_s',
              0, 1000, read_only=True),
    ParamSpec('start_delay_s', 0.0, 'Wall time before the first sample (after start_subscribers '
              'are there), so that a recorder subscribes to every topic before the run, s',
              0.0, 60.0, read_only=True),
    ParamSpec('plant_params_file', '', 'Plant parameter file (YAML of PlantParams fields, as '
              'dualpam calibrate writes; e.g. config/plant.yaml); empty: the built-in '
              'calibrated twin', read_only=True),
)


@dataclass(frozen=True)
class PlantConfig:
    """Validated plant-node settings (see `SPECS`; periods in ns, wall times in s).

    `n_samples` is the run length in samples (None: run until stopped); `retry_s` and
    `timeout_s` are the lockstep retry and timeout, the only live settings; `physics` the
    plant's constants (from `plant_params_file`, read when the settings are built).
    """

    sample_period_ns: int
    seed: int
    repeat: int
    lockstep: bool
    retry_s: float
    timeout_s: float
    n_samples: int | None
    start_subscribers: int
    start_delay_s: float
    physics: PlantParams = PlantParams()

    @classmethod
    def from_values(cls, v: dict) -> 'PlantConfig':
        """Build from ``{name: value}`` of `SPECS` (ValueError for an unusable parameter file)."""
        period_ns = int(round(1e9 / v['sample_rate_hz']))
        physics = PlantParams()
        if v.get('plant_params_file', ''):
            try:
                physics = load_plant_params(v['plant_params_file'])
            except CommandError as exc:
                raise ValueError(f'plant_params_file: {exc}') from None
        return cls(period_ns, v['seed'], v['repeat'], v['lockstep'], v['lockstep_retry_s'],
                   v['lockstep_timeout_s'], int(round(v['duration_s'] * 1e9 / period_ns)) or None,
                   v['start_subscribers'], v['start_delay_s'], physics)

    def plant_params(self) -> PlantParams:
        """The plant's `PlantParams` (`physics`) with this sample period."""
        params = self.physics
        if params.sample_period_s != self.sample_period_ns * 1e-9:
            params = replace(params, sample_period_s=self.sample_period_ns * 1e-9)
        return params
