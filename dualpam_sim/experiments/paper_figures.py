"""The paper's results on the real actuator, for tables and calibration targets: PID and PID+FF
on every reference, PID+AF on the 8 s ones (its frequency-sweep rows are not released: the twin
predicts them).

Source: Shen, Miyazaki, Ohno, Sogabe and Kawashima, "Trajectory Tracking Control of Dual-PAM
Soft Actuator with Hysteresis Compensator", IEEE Robotics and Automation Letters, 2023,
DOI 10.1109/LRA.2023.3334098, Tables III and IV, PID and PID+FF columns, and the PID+AF
column's amplitude sweep (Table IV and the 20 deg, 8 s row). Errors e = theta_d - theta in deg,
Var in deg^2; 7 periods played, the central 5 scored, mean of 5 repeats. The same figures, as
target tables for ``dualpam calibrate``, are ``test/data/paper_pid_baseline.csv``,
``test/data/paper_pid_ff.csv`` and ``test/data/paper_pid_af_8s.csv``.
"""
from typing import Optional

__all__ = ['METRICS', 'PAPER_PID', 'PAPER_PID_AF', 'PAPER_PID_FF', 'PAPER_TABLES', 'paper_figures',
           'paper_pid']

#: Column order of each row of `PAPER_PID` and `PAPER_PID_FF`.
METRICS = ('mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg', 'var_deg2')

#: (amplitude deg, period s) -> (MAE, RMSE, e_max, e_min, Var) of PID on the real actuator.
PAPER_PID = {
    (10.0, 8.0): (1.3, 1.5, 3.3, -4.0, 2.3),
    (15.0, 8.0): (1.9, 2.3, 4.5, -5.9, 5.3),
    (20.0, 8.0): (1.9, 2.3, 5.6, -6.6, 5.4),
    (25.0, 8.0): (2.5, 3.1, 6.6, -8.3, 9.4),
    (30.0, 8.0): (3.4, 4.2, 8.4, -11.0, 17.0),
    (20.0, 10.0): (1.6, 1.9, 3.9, -5.1, 3.5),
    (20.0, 6.0): (2.4, 3.0, 6.8, -8.4, 9.0),
    (20.0, 4.0): (4.6, 5.4, 11.0, -13.0, 30.0),
    (20.0, 2.0): (9.1, 12.0, 24.0, -22.0, 130.0),
}

#: (amplitude deg, period s) -> (MAE, RMSE, e_max, e_min, Var) of PID+FF on the real actuator.
PAPER_PID_FF = {
    (10.0, 8.0): (0.56, 0.83, 2.6, -2.8, 0.73),
    (15.0, 8.0): (0.78, 0.94, 2.8, -2.9, 0.88),
    (20.0, 8.0): (1.0, 1.5, 4.1, -5.0, 2.1),
    (25.0, 8.0): (1.4, 1.7, 4.1, -5.7, 2.9),
    (30.0, 8.0): (1.8, 2.4, 6.1, -9.1, 5.8),
    (20.0, 10.0): (0.76, 1.0, 2.7, -3.1, 1.1),
    (20.0, 6.0): (1.7, 1.9, 5.1, -6.4, 3.6),
    (20.0, 4.0): (1.9, 2.7, 7.4, -9.4, 7.6),
    (20.0, 2.0): (5.4, 7.2, 16.0, -17.0, 51.0),
}

#: (amplitude deg, period s) -> (MAE, RMSE, e_max, e_min, Var) of PID+AF on the real actuator,
#: the 8 s rows (on the rig PID+AF's RMSE is 0.61-0.71 of PID+FF's there).
PAPER_PID_AF = {
    (10.0, 8.0): (0.42, 0.51, 1.6, -1.7, 0.26),
    (15.0, 8.0): (0.53, 0.66, 2.0, -2.3, 0.44),
    (20.0, 8.0): (0.72, 0.97, 2.8, -3.1, 0.94),
    (25.0, 8.0): (0.88, 1.2, 3.8, -4.3, 1.5),
    (30.0, 8.0): (1.2, 1.7, 4.4, -6.1, 3.0),
}

#: Method label -> the paper's table of that method.
PAPER_TABLES = {'PID': PAPER_PID, 'PID+FF': PAPER_PID_FF, 'PID+AF': PAPER_PID_AF}


def paper_figures(method_label: str, amplitude_deg: float, period_s: float) -> Optional[dict]:
    """The paper's metrics of one method (``PID``, ``PID+FF`` or ``PID+AF``) and reference, or
    None (PID+AF off the 8 s rows: not released).

    A dict keyed by `METRICS` (deg, Var in deg^2).
    """
    row = PAPER_TABLES.get(method_label, {}).get((float(amplitude_deg), float(period_s)))
    return None if row is None else dict(zip(METRICS, row))


def paper_pid(amplitude_deg: float, period_s: float) -> Optional[dict]:
    """The paper's PID metrics for one reference as a dict keyed by `METRICS`, or None."""
    return paper_figures('PID', amplitude_deg, period_s)

