"""The closed loop on the core: compensator, pressure loops and simulated plant, over many runs.

Per sample k (t_k = k T, T = 2 ms by default), for every run at once:

1. the AI volts of sample k are turned into angle (deg) and pressures (kPa gauge) with
   `dualpam_drivers.daq.analog_scaling`, the conversion the DAQ driver uses;
2. the compensator (`compensator_step`: both sides, B mirrored) turns theta_d(t_k) and theta_k
   into P_d,A and P_d,B; the pressure loops (`pressure_loop_step`) turn P_d - p into valve
   volts, quantised and clamped to the AO board's 0-10 V by `analog_scaling.quantize_ao`;
3. the plant integrates one sample period with those volts held (zero-order hold) and returns
   the AI volts of sample k+1.

Causality: the command computed from sample k is applied over [t_k, t_k+1), so its effect is
first measured at sample k+1 -- one sample of delay between measurement and response, as in a
DAQ loop that reads, computes and writes once per tick (computation time taken as zero).

Runs: a `Job` is (reference, method, repeat), optionally with outer gains of its own (the gain
sweep). All jobs of a batch run through the very compiled per-sample laws the nodes run,
with one settings row per run (`_control`), in one compiled loop over runs and samples on the
simulated plant (`_run_simulated`, a chunk of samples at a time). Jobs of different
durations run to the longest one, each holding its reference's last value after its own end.
The batch hands out one `dualpam_control.evaluation.run_record.RunRecord` per job, in job
order, each trimmed to its own samples (views into the batch's arrays, no copies); score them
with `dualpam_control.evaluation.scoring.score_record`.

Seeds: run i's plant (its per-run stiffness and friction factors, then its sensor noise) draws
from ``numpy.random.default_rng([seed, repeat_i])``, the same stream a
``Plant(params, n=1, seed=[seed, repeat_i])`` would use. So a run does not depend on the batch
it is in, the same seed gives the same trajectory, and the methods of one repeat meet the very
same plant and noise (common random numbers: their differences are the methods').
"""
from dataclasses import dataclass
from typing import Optional, Sequence

import numba
import numpy as np

from dualpam_control.core import compensator as comp_law
from dualpam_control.core import pressure_loop as inner_law
from dualpam_control.core.adaptive_gain import AdaptiveGainParams
from dualpam_control.core.compensator import CompensatorConfig, Method
from dualpam_control.core.outer_loop import OuterGains, PressureLimits
from dualpam_control.core.pressure_loop import PressureLoop, PressureLoopGains
from dualpam_control.core.pseudo_diff import DEFAULT_TAU_S
from dualpam_control.evaluation.metrics import gain_amplification
from dualpam_control.evaluation.reference_info import describe_reference
from dualpam_control.evaluation.run_record import RunRecord
from dualpam_drivers import rig
from dualpam_drivers.compiled import compiled
from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_sim.physics import plant as plant_model
from dualpam_sim.physics.params import PlantParams

__all__ = ['SOURCE', 'Job', 'reference_duration', 'ControllerSettings', 'SimulatedPlant',
           'simulate_jobs', 'simulate']

#: `RunRecord.source` of the runs made here.
SOURCE = 'closed loop on the core'
#: Samples run per compiled call, and of sensor noise drawn per run at a time (bounds the
#: noise buffer's memory).
_CHUNK = 1024


@dataclass(frozen=True)
class Job:
    """One closed-loop run.

    Attributes
    ----------
    reference : object
        A `dualpam_control.core.references` reference: ``value(t_s)`` in deg, vectorised over t.
    method : Method or str
        ``pid``, ``pid_ff`` or ``pid_af``.
    repeat : int
        Repeat index; with the batch seed it selects the plant's variation and noise.
    duration_s : float, optional
        Run length, s; default the reference's own duration.
    window_s : (float, float), optional
        Scored time window [start, end), s; default the reference's scoring window (the central
        periods of a periodic reference, see `dualpam_control.evaluation.scoring`).
    outer : OuterGains, optional
        Side A's outer gains and K_ff for this run (B mirrored); default the batch's
        `ControllerSettings.outer`.
    """

    reference: object
    method: Method
    repeat: int = 0
    duration_s: Optional[float] = None
    window_s: Optional[tuple[float, float]] = None
    outer: Optional[OuterGains] = None

    def __post_init__(self):
        try:
            object.__setattr__(self, 'method', Method(self.method))
        except ValueError:
            raise ValueError(f'Job.method must be one of {[m.value for m in Method]}, '
                             f'got {self.method!r}') from None
        if int(self.repeat) != self.repeat or self.repeat < 0:
            raise ValueError(f'Job.repeat must be a non-negative integer, got {self.repeat!r}')
        duration = (reference_duration(self.reference) if self.duration_s is None
                    else self.duration_s)
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f'Job.duration_s [s] must be finite and > 0, got {duration!r}')
        object.__setattr__(self, 'duration_s', float(duration))
        if self.window_s is not None:
            t0, t1 = (float(v) for v in self.window_s)
            if not 0 <= t0 < t1 <= self.duration_s + 1e-9:
                raise ValueError(f'Job.window_s [s] must satisfy 0 <= start < end <= '
                                 f'{self.duration_s}, got {self.window_s!r}')
            object.__setattr__(self, 'window_s', (t0, t1))
        if self.outer is not None and not isinstance(self.outer, OuterGains):
            raise ValueError(f'Job.outer must be an OuterGains, got {self.outer!r}')


def reference_duration(reference: object) -> float:
    """The duration of a reference, s (its ``duration_s`` attribute)."""
    duration = getattr(reference, 'duration_s', None)
    if duration is None:
        raise ValueError(f'{type(reference).__name__} has no duration_s: give Job.duration_s')
    return float(duration)


@dataclass(frozen=True)
class ControllerSettings:
    """Controller parameters shared by all runs of a batch (the paper's by default).

    Attributes
    ----------
    outer : OuterGains
        Side A's outer-loop gains and K_ff (B mirrored).
    adaptive : AdaptiveGainParams
        Parameters of the adaptive law (used by ``pid_af``).
    inner : PressureLoopGains
        Inner pressure-loop gains, both sides.
    limits : PressureLimits
        P_d bounds, kPa gauge.
    p_start_kpa : (float, float)
        P_d of (A, B) at the start, kPa gauge.
    pseudo_diff_tau_s : float
        Filter constant of the pseudo-differentiator, s.
    valve_centre_v : float
        Valve centre voltage, V.
    """

    outer: OuterGains = OuterGains()
    adaptive: AdaptiveGainParams = AdaptiveGainParams()
    inner: PressureLoopGains = PressureLoopGains()
    limits: PressureLimits = PressureLimits()
    p_start_kpa: tuple[float, float] = (rig.P_START_A_KPA, rig.P_START_B_KPA)
    pseudo_diff_tau_s: float = DEFAULT_TAU_S
    valve_centre_v: float = rig.VALVE_CENTRE_V


class SimulatedPlant:
    """The `dualpam_sim.physics.plant` physics as the runner's plant model (shared params).

    The runner talks to a plant model through four members, so that tests can put a plant of
    their own in its place: ``sample_period_s``; ``initial_state(rngs)`` (one generator per
    run, drawn from in the order `Plant` draws: the per-run variation first); ``read(state,
    noise)`` -> AI volts (n, 3); ``step(state, ao_volts, noise)`` -> (state, AI volts), with
    ``noise`` standard normal draws of shape (n, 3).  This one's state is the compiled step's
    rows (`plant.vented_rows`), and the runner steps it inside its compiled loop
    (`_run_simulated`, `plant.plant_step` on each row), so it needs no ``step``.
    """

    def __init__(self, params: Optional[PlantParams] = None):
        self.params = PlantParams() if params is None else params
        self.sample_period_s = self.params.sample_period_s
        self.constants = plant_model.plant_constants(self.params)

    def initial_state(self, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """Vented state rows of len(rngs) runs, each run's variation from its own generator."""
        return np.concatenate([plant_model.vented_rows(self.params, 1, r) for r in rngs])

    def read(self, state: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """AI volts of `state` without advancing, shape (n, 3)."""
        ai = np.empty((state.shape[0], 3))
        plant_model.plant_read_batch(state, self.constants, np.ascontiguousarray(noise), ai)
        return ai


def _noise(rngs: Sequence[np.random.Generator], samples: int) -> np.ndarray:
    """The next `samples` standard normal draws of every run from its own generator, shape
    (n_runs, samples, 3)."""
    out = np.empty((len(rngs), samples, 3))
    for r, run in zip(rngs, out):
        r.standard_normal(out=run)
    return out


@compiled
def _control(i: int, k: int, t_s: float, period_s: float, theta_d: float, ai: np.ndarray,
             comp: np.ndarray, cfgs: np.ndarray, comp_out: np.ndarray, inner: np.ndarray,
             inner_cfg: np.ndarray, theta_rec: np.ndarray, kp_rec: np.ndarray,
             p_rec: np.ndarray, p_ref_rec: np.ndarray, u_rec: np.ndarray) -> None:
    """Sample `k` (stamp `t_s` [s]) of run `i`: its AI volts `ai` (3) to angle and pressures,
    the compensator and both pressure loops over `period_s` [s]; the record's sample k of run
    i (theta, K_P, p, P_d, and the AO volts the plant then holds) filled."""
    theta = scaling.volts_to_angle_deg(ai[0])
    comp_law.compensator_step(comp[i], cfgs[i], t_s, theta_d, theta, comp_out[i])
    for side in range(2):
        p = scaling.volts_to_pressure_kpa(ai[1 + side])
        p_ref = comp_out[i, comp_law.OUT_P_A + side]
        volts = inner_law.pressure_loop_step(inner[2 * i + side], inner_cfg, p_ref, p, period_s)
        p_rec[i, k, side], p_ref_rec[i, k, side] = p, p_ref
        u_rec[i, k, side] = scaling.quantize_ao(volts)
    theta_rec[i, k], kp_rec[i, k] = theta, comp_out[i, comp_law.OUT_KP]


@compiled
def _control_all(k: int, t_s: float, period_s: float, theta_d: np.ndarray, ai: np.ndarray,
                 comp: np.ndarray, cfgs: np.ndarray, comp_out: np.ndarray, inner: np.ndarray,
                 inner_cfg: np.ndarray, theta_rec: np.ndarray, kp_rec: np.ndarray,
                 p_rec: np.ndarray, p_ref_rec: np.ndarray, u_rec: np.ndarray) -> None:
    """`_control` of sample `k` for every run (a plant model of a test's, stepped in Python)."""
    for i in range(ai.shape[0]):
        _control(i, k, t_s, period_s, theta_d[i, k], ai[i], comp, cfgs, comp_out, inner,
                 inner_cfg, theta_rec, kp_rec, p_rec, p_ref_rec, u_rec)


@compiled(parallel=True)
def _run_simulated(k0: int, k1: int, n_steps: int, t: np.ndarray, period_s: float,
                   theta_d: np.ndarray, ai: np.ndarray, noise: np.ndarray, comp: np.ndarray,
                   cfgs: np.ndarray, comp_out: np.ndarray, inner: np.ndarray,
                   inner_cfg: np.ndarray, rows: np.ndarray, constants, theta_rec: np.ndarray,
                   kp_rec: np.ndarray, p_rec: np.ndarray, p_ref_rec: np.ndarray,
                   u_rec: np.ndarray) -> None:
    """Samples k0 <= k < k1 of every run i on the simulated plant: `_control`, then the plant
    step over the sample with the AO volts held (`noise[i, k - k0]`; not after the last)."""
    for i in numba.prange(ai.shape[0]):                 # the runs are independent
        for k in range(k0, k1):
            _control(i, k, t[k], period_s, theta_d[i, k], ai[i], comp, cfgs, comp_out, inner,
                     inner_cfg, theta_rec, kp_rec, p_rec, p_ref_rec, u_rec)
            if k + 1 < n_steps:
                plant_model.plant_step(rows[i], constants, u_rec[i, k, 0], u_rec[i, k, 1],
                                       noise[i, k - k0], ai[i])


def simulate_jobs(jobs: Sequence[Job], seed: int = 0, plant_params: Optional[PlantParams] = None,
                  settings: Optional[ControllerSettings] = None,
                  plant: Optional[object] = None) -> tuple[RunRecord, ...]:
    """Run `jobs` together in one vectorised batch; returns one `RunRecord` per job, in order.

    Each record holds t (s), theta_d and theta (deg), p and P_d of (A, B) (kPa gauge), the
    valve volts as written (AO-quantised; u[k] holds over [t_k, t_k+1)), K_P (kPa/deg) and
    K_P/K_P(0), trimmed to the job's own duration, with the job's reference, method, repeat,
    window and the batch seed as metadata.

    Parameters
    ----------
    jobs : sequence of Job
    seed : int
        Batch seed; run i's plant and noise come from ``default_rng([seed, jobs[i].repeat])``.
    plant_params : PlantParams, optional
        Plant constants shared by all runs (default ``PlantParams()``).
    settings : ControllerSettings, optional
        Controller parameters shared by all runs (the paper's by default).
    plant : plant model, optional
        Replaces ``SimulatedPlant(plant_params)`` (see `SimulatedPlant` for the interface).
    """
    jobs = tuple(jobs)
    if not jobs:
        raise ValueError('simulate_jobs needs at least one job')
    if plant is None:
        plant = SimulatedPlant(plant_params)
    elif plant_params is not None:
        raise ValueError('give plant_params or plant, not both')
    cfg = ControllerSettings() if settings is None else settings
    T = plant.sample_period_s
    n = len(jobs)
    n_valid = np.array([int(round(j.duration_s / T)) + 1 for j in jobs])
    n_steps = int(n_valid.max())
    t = np.arange(n_steps) * T

    # Each run's compensator settings, one row per run (methods and outer gains may differ).
    cfgs = np.array([CompensatorConfig(method=j.method, outer=j.outer or cfg.outer,
                                       adaptive=cfg.adaptive,
                                       pseudo_diff_tau_s=cfg.pseudo_diff_tau_s)
                     .vector(cfg.limits, T) for j in jobs])
    p_start = np.clip(np.asarray(cfg.p_start_kpa, dtype=float), cfg.limits.p_min_kpa,
                      cfg.limits.p_max_kpa)
    comp = comp_law.initial_state(0.0, np.tile(p_start, (n, 1)))
    comp[:, comp_law.KP] = [(j.outer or cfg.outer).kp0_kpa_per_deg for j in jobs]
    comp_out = np.zeros((n, comp_law.OUT_SIZE))
    inner = PressureLoop(cfg.inner, centre_v=cfg.valve_centre_v)
    inner_cfg = inner.vector()
    inner_states = np.zeros((2 * n, inner_law.STATE_SIZE))

    # References, sampled up front, each held at its last value after its own end.
    theta_d = np.empty((n, n_steps))                   # run-major, as the record
    for i, job in enumerate(jobs):
        tk = np.minimum(t, (n_valid[i] - 1) * T)
        theta_d[i] = np.asarray(job.reference.value(tk), dtype=float)

    rngs = [np.random.default_rng([seed, job.repeat]) for job in jobs]
    state = plant.initial_state(rngs)
    ai = plant.read(state, _noise(rngs, 1)[:, 0])

    # The record, run-major (one row per run), written in place sample by sample; chunks of
    # samples bound the noise buffer's memory.
    series = {'theta': np.empty((n, n_steps)), 'kp': np.empty((n, n_steps)),
              'p': np.empty((n, n_steps, 2)), 'p_ref': np.empty((n, n_steps, 2)),
              'u': np.empty((n, n_steps, 2))}
    rec = (series['theta'], series['kp'], series['p'], series['p_ref'], series['u'])
    for k0 in range(0, n_steps, _CHUNK):
        k1 = min(k0 + _CHUNK, n_steps)
        noise = _noise(rngs, k1 - k0 if k1 < n_steps else k1 - k0 - 1)
        if isinstance(plant, SimulatedPlant):
            _run_simulated(k0, k1, n_steps, t, T, theta_d, ai, noise, comp, cfgs,
                           comp_out, inner_states, inner_cfg, state, plant.constants, *rec)
            continue
        for k in range(k0, k1):
            _control_all(k, t[k], T, theta_d, ai, comp, cfgs, comp_out, inner_states,
                         inner_cfg, *rec)
            if k + 1 < n_steps:
                state, ai = plant.step(state, series['u'][:, k], noise[:, k - k0])
    series['theta_d'] = theta_d
    records = []
    for i, job in enumerate(jobs):
        m = int(n_valid[i])
        kp0 = (job.outer or cfg.outer).kp0_kpa_per_deg
        kp_i = series['kp'][i, :m]
        records.append(RunRecord(
            t_s=t[:m], theta_deg=series['theta'][i, :m], theta_d_deg=series['theta_d'][i, :m],
            p_kpa=series['p'][i, :m], p_ref_kpa=series['p_ref'][i, :m],
            valve_v=series['u'][i, :m], kp_kpa_per_deg=kp_i,
            kp_amplification=gain_amplification(kp_i, kp0),
            reference=describe_reference(job.reference), method=job.method, repeat=job.repeat,
            seed=seed, source=SOURCE, time_origin='the reference start (sample 0)',
            window_s=job.window_s, kp0_kpa_per_deg=kp0))
    return tuple(records)


def simulate(reference: object, method: Method, repeats: int = 5, seed: int = 0,
             plant_params: Optional[PlantParams] = None,
             settings: Optional[ControllerSettings] = None, duration_s: Optional[float] = None,
             window_s: Optional[tuple[float, float]] = None,
             plant: Optional[object] = None) -> tuple[RunRecord, ...]:
    """Run one reference with one method `repeats` times (one batch); one `RunRecord` per repeat.

    See `simulate_jobs` for `seed`, `plant_params`, `settings` and `plant`, and `Job` for
    `duration_s` and `window_s`.
    """
    jobs = [Job(reference, method, r, duration_s, window_s) for r in range(int(repeats))]
    return simulate_jobs(jobs, seed, plant_params, settings, plant)
