"""`RunRecord`: one recorded run of the actuator, sample by sample, with what is known about it.

The one result type of a run, whoever made it: the vectorised closed loop on the core
(`dualpam_sim.experiments.closed_loop`), the node graph run in one process
(`dualpam_bringup.graph.in_process`), a recorded bag (`dualpam_control.tools.score`) and the
open-loop hysteresis characterisation (`dualpam_sim.experiments.characterize`).  Series are in
the core's units (deg, kPa gauge, V, s; `dualpam_drivers.units` converts from the wire), one row
per sample; a series a source does not have is None, and a sample a signal is missing for is
NaN.  Per-side series have a trailing (A, B) axis.
"""
from dataclasses import dataclass, field
from typing import Optional, Sequence, Union

import numpy as np

from dualpam_control.core.compensator import Method
from dualpam_control.evaluation.reference_info import ReferenceInfo

__all__ = ['METHOD_LABEL', 'RunRecord']

#: Labels of the methods as the paper prints them.
METHOD_LABEL = {Method.PID: 'PID', Method.PID_FF: 'PID+FF', Method.PID_AF: 'PID+AF'}

#: Series with one value per sample.
_SCALAR_SERIES = ('theta_deg', 'theta_d_deg', 'kp_kpa_per_deg', 'kp_amplification', 'stamp_ns')
#: Series with an (A, B) pair per sample.
_SIDE_SERIES = ('p_kpa', 'p_ref_kpa', 'valve_v', 'ao_v')


@dataclass(frozen=True, eq=False)
class RunRecord:
    """One run, one row per sample.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Sample time from the run's time origin (`time_origin`), s.
    theta_deg : ndarray, shape (n,)
        Measured bending angle, deg.
    theta_d_deg : ndarray, shape (n,), optional
        Reference angle, deg (None for an open-loop run).
    p_kpa, p_ref_kpa : ndarray, shape (n, 2), optional
        Measured pressures and pressure references P_d of (A, B), kPa gauge.
    valve_v : ndarray, shape (n, 2), optional
        Valve commands of (A, B), V: the pressure loops' output (the closed loop on the core
        records them as written, AO-quantised).
    ao_v : ndarray, shape (n, 2), optional
        Volts the DAQ driver wrote to the AO board for the sample (vent included).
    kp_kpa_per_deg : ndarray, shape (n,), optional
        Outer gain K_P(k) in use, kPa/deg (side A's sign).
    kp_amplification : ndarray, shape (n,), optional
        K_P(k) / K_P(0), dimensionless.
    stamp_ns : ndarray of int64, shape (n,), optional
        Header stamp of each sample, ns (recorded runs).
    reference : ReferenceInfo
        The reference: description, parameters, period and periods played.
    method : Method, optional
        Compensation method (``pid``, ``pid_ff``, ``pid_af``); None for an open-loop run or a
        bag that does not say.
    repeat : int, optional
        Repeat index within an experiment.
    seed : int or sequence of int, optional
        Seed of the plant's variation and noise.
    source : str
        What made the record (a bag's path, ``closed loop on the core``, ...).
    time_origin : str
        What t = 0 is, for people.
    window_s : (float, float), optional
        Scored window [start, end), s, chosen when the run was made (None: the reference's).
    kp0_kpa_per_deg : float, optional
        K_P(0), kPa/deg.
    """

    t_s: np.ndarray
    theta_deg: np.ndarray
    theta_d_deg: Optional[np.ndarray] = None
    p_kpa: Optional[np.ndarray] = None
    p_ref_kpa: Optional[np.ndarray] = None
    valve_v: Optional[np.ndarray] = None
    ao_v: Optional[np.ndarray] = None
    kp_kpa_per_deg: Optional[np.ndarray] = None
    kp_amplification: Optional[np.ndarray] = None
    stamp_ns: Optional[np.ndarray] = None
    reference: ReferenceInfo = field(default_factory=ReferenceInfo)
    method: Optional[Method] = None
    repeat: Optional[int] = None
    seed: Union[int, Sequence[int], None] = None
    source: str = ''
    time_origin: str = ''
    window_s: Optional[tuple[float, float]] = None
    kp0_kpa_per_deg: Optional[float] = None

    def __post_init__(self):
        t = np.asarray(self.t_s, dtype=float)
        if t.ndim != 1 or t.size == 0:
            raise ValueError(f'RunRecord.t_s must be a non-empty 1-D array, got shape {t.shape}')
        object.__setattr__(self, 't_s', t)
        n = t.size
        for name in _SCALAR_SERIES + _SIDE_SERIES:
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.asarray(value, dtype=np.int64 if name == 'stamp_ns' else float)
            want = (n,) if name in _SCALAR_SERIES else (n, 2)
            if arr.shape != want:
                raise ValueError(f'RunRecord.{name} must have shape {want} (one row per '
                                 f'sample of t_s), got {arr.shape}')
            object.__setattr__(self, name, arr)
        if self.method is not None:
            object.__setattr__(self, 'method', Method(self.method))
        if self.window_s is not None:
            start, end = (float(v) for v in self.window_s)
            if not start < end:
                raise ValueError(f'RunRecord.window_s [s] must be (start, end) with start < end,'
                                 f' got {self.window_s!r}')
            object.__setattr__(self, 'window_s', (start, end))

    @property
    def method_label(self) -> str:
        """The method as the paper prints it (PID, PID+FF, PID+AF), or '' if unknown."""
        return '' if self.method is None else METHOD_LABEL[self.method]

    @property
    def error_deg(self) -> np.ndarray:
        """Tracking error e = theta_d - theta, deg (ValueError without a reference angle)."""
        if self.theta_d_deg is None:
            raise ValueError(f'{self.source or "this run"}: no reference angle recorded')
        return self.theta_d_deg - self.theta_deg
