"""Compile every per-sample law now (or load it from the JIT cache): ``python -m
dualpam_bringup.compile_laws``.

The `run` script calls this after installing the package, so that the first node, experiment
or test of a new version does not wait for numba (about 30 s on 2 cores: 5 s for the nodes'
paths, the rest for the batch loop).  A process with a warm cache loads the laws in
milliseconds (`dualpam_drivers.compiled`).
"""
import sys

from dualpam_control.core.compensator import Compensator, Method
from dualpam_control.core.pressure_loop import PressureLoop
from dualpam_control.core.references import Sinusoid
from dualpam_sim.experiments.closed_loop import Job, simulate_jobs
from dualpam_sim.physics.plant import Plant

__all__ = ['compile_laws', 'main']


def compile_laws() -> None:
    """The nodes' paths and the experiments' batch loop, once each."""
    Compensator.compile_now()
    PressureLoop.compile_now()
    Plant().compile_now()
    simulate_jobs([Job(Sinusoid(period_s=0.2, cycles=1), Method.PID_AF)])


def main() -> int:
    compile_laws()
    return 0


if __name__ == '__main__':
    sys.exit(main())
