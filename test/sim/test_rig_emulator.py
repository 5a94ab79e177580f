"""The rig emulator: the fake boards joined to the twin, paced by the fake board's clock.

- gated, the whole hardware path (libcaio callbacks, calibration, trips, AO writes) sees
  exactly what an independent `Plant` stepped with the volts a 16-bit +-10 V AO board puts out
  gives, sample by sample;
- the core's pressure loops close the loop through that path and hold a pressure step, on
  a deliberately miscalibrated sensor that the rig's calibration undoes;
- free running, it steps on the board's clock.
"""
import math
import threading

import numpy as np
import pytest

from dualpam_control.core.pressure_loop import PressureLoop
from dualpam_drivers.daq.contec.backend import ContecBackend
from dualpam_drivers.daq.rig_config import SPECS, RigConfig
from dualpam_drivers.daq.sensor_scale import LinearCalibration
from dualpam_drivers.parameters import defaults
from dualpam_sim.physics.plant import Plant
from dualpam_sim.rig_emulator.emulator import NOMINAL_PRESSURE_SENSOR, RigEmulator

AI, AO = 'AIO000', 'AIO001'


def config(board, **rig):
    values = defaults(SPECS)
    values.update({'rig.library': str(board.library), 'rig.guardian': False,
                   'rig.angle_source': 'ai', 'rig.angle_cal_raw_2': 4.5,
                   'rig.clock_timeout_samples': 100000, 'rig.max_backlog_samples': 1000})
    values.update({f'rig.{k}': v for k, v in rig.items()})
    return RigConfig.from_values(values)


def ao_board(v):
    """What a 16-bit +-10 V output makes of `v` volts (nearest of 65536 codes)."""
    lsb = 20.0 / 65536
    return -10.0 + math.floor((v + 10.0) / lsb + 0.5) * lsb


class Harness:
    """A driver stand-in answering each sample with ``answer(backend)``; stops after `n`."""

    def __init__(self, backend, answer, n):
        self.backend, self.answer, self.n = backend, answer, n
        self.readings = []
        self.done = threading.Event()

    def on_sample(self):
        if self.done.is_set():
            return
        stamp, _ = self.backend.read_inputs()
        self.readings.append(self.backend.reading)
        self.backend.write_outputs(stamp, self.answer(self.backend))
        if len(self.readings) >= self.n:
            self.done.set()


def run(board, cfg, answer, n, **emulator):
    backend = ContecBackend(cfg, 500.0)
    harness = Harness(backend, answer, n)
    # a long answer timeout: every sample is answered, however loaded the machine is
    emu = RigEmulator(board, cfg, answer_timeout_s=30.0, **emulator)
    board.gate(AI)
    backend.open(None, harness.on_sample)
    emu.start(gated=True)
    try:
        assert harness.done.wait(120.0), f'{len(harness.readings)} samples only'
    finally:
        emu.stop()
        backend.close()
    return harness.readings, emu


def arm_then(volts):
    def answer(backend):
        if not backend.safety.live:
            assert backend.arm()[0]          # the vented twin reads in range
        return volts
    return answer


def test_gated_hardware_path_equals_the_plant_sample_by_sample(board):
    cfg = config(board)
    n = 60
    readings, emu = run(board, cfg, arm_then((6.0, 4.0)), n)
    assert emu.late_answers == 0
    ref = Plant()                        # read once at the start, then one step per sample
    expected = [ref.read()[0]] + [ref.step(np.array([[ao_board(6.0), ao_board(4.0)]]))[0]
                                  for _ in range(n - 1)]
    for k, (r, (v_angle, v_a, v_b)) in enumerate(zip(readings, expected)):
        assert r.pressure_v == (np.float32(v_a), np.float32(v_b)), k   # exact: 16-bit codes
        assert r.angle_deg == pytest.approx(v_angle / 0.05, abs=1e-3), k
    assert readings[-1].pressure_kpa[0] > 20.0 > readings[0].pressure_kpa[0]   # A filled


def test_pressure_loops_hold_a_step_through_the_hardware_path(board):
    """The core's pressure loops on calibrated readings; sensor A is miscalibrated (1.1 V at
    0 kPa, 240 kPa/V) and the rig's calibration says so, so the loop holds the true pressure."""
    sensor_a = LinearCalibration(1.1, 240.0)
    cfg = config(board, pressure_a_offset_v=1.1, pressure_a_kpa_per_v=240.0)
    loop = PressureLoop(shape=(2,))
    target = np.array([300.0, 0.0])

    def answer(backend):
        volts = loop.update(target, np.array(backend.reading.pressure_kpa), 0.002)
        if not backend.safety.live:
            backend.arm()
        return tuple(volts)

    n = 750                                       # 1.5 s
    readings, emu = run(board, cfg, answer, n, pressure_sensors=(sensor_a, NOMINAL_PRESSURE_SENSOR))
    p_true = emu.pressure_kpa
    p_read = readings[-1].pressure_kpa
    assert p_true[0] == pytest.approx(300.0, abs=15.0)
    assert p_read[0] == pytest.approx(p_true[0], abs=1.0)      # the calibration undid it
    # what the nominal law would have read from the same volts: (V - 1) * 250
    v_a = readings[-1].pressure_v[0]
    assert (v_a - 1.0) * 250.0 - p_true[0] == pytest.approx(
        (sensor_a.raw(p_true[0]) - 1.0) * 250.0 - p_true[0], abs=1.0)
    assert abs((v_a - 1.0) * 250.0 - p_true[0]) > 20.0
    assert emu.late_answers == 0


def test_free_running_it_steps_on_the_board_clock(board):
    cfg = config(board)
    seen = []
    backend = ContecBackend(cfg, 500.0)
    emu = RigEmulator(board, cfg)
    backend.open(None, lambda: seen.append(backend.reading))
    emu.start()
    try:
        assert board.wait(lambda: emu.steps >= 10 and len(seen) >= 10, timeout_s=20.0)
    finally:
        emu.stop()
        backend.close()
    assert emu.steps <= board.latches(AI)             # at most one step per latch
    assert len({r.pressure_v for r in seen}) > 1       # the inputs moved with the plant
