"""The rig emulator: the fake Contec boards joined to the twin (`dualpam_sim.physics.plant.Plant`).

Each sample it reads the valve volts from the fake AO board (undoing the plumbing of
`RigConfig.board_volts`), steps the plant one sample, and writes the sensor volts to the fake
AI board's channels of `RigConfig` (and the angle to an AI channel, or to a fake I2C sensor).
It is paced by the fake board's clock:

- free running (`start()`): after each latch of the AI board (a clock tick, or an
  ``AioMultiAiEx`` of the software-timed backend) it steps once, in real time.  One plant
  step must then fit in a sample period (latches it did not see one by one, because it was
  still stepping or not scheduled, are counted in `unseen`: it steps once for them);
- gated (``start(gated=True)``): the emulator drives the board's clock: it writes the inputs,
  permits one tick, waits for that sample's answer on the AO board (at most `answer_timeout_s`,
  then it steps with the held volts, as the lockstep plant does), steps and permits the next.
  The closed loop is then deterministic and as fast as the hardware path answers.  With
  ``ready`` (a callable), the next tick also waits until ``ready()`` is true (at most
  `answer_timeout_s` again): a test waits there for the slower parts of the graph (the
  position loops' P_d of the sample), so no part falls behind however loaded the machine.

The sensors can be miscalibrated on purpose (`pressure_sensors`, `angle_sensor`: the emulated
transducers' volts -> engineering-unit laws), so a test sees the rig's calibration undo them.
"""
import threading
import time

import numpy as np

from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_drivers.daq.rig_config import RigConfig
from dualpam_drivers.daq.sensor_scale import LinearCalibration
from dualpam_sim.physics.plant import Plant
from dualpam_sim.rig_emulator.fake_board import FakeBoard
from dualpam_sim.rig_emulator.fake_i2c import FakeBendLabsBus

__all__ = ['NOMINAL_ANGLE_SENSOR', 'NOMINAL_PRESSURE_SENSOR', 'RigEmulator']

#: The nominal pressure sensor: volts -> kPa gauge (1 V at 0 kPa, 250 kPa/V).
NOMINAL_PRESSURE_SENSOR = LinearCalibration(scaling.PRESSURE_OFFSET_V,
                                            1.0 / scaling.PRESSURE_V_PER_KPA)
#: The nominal analog angle front end: volts -> deg (0.05 V/deg).
NOMINAL_ANGLE_SENSOR = LinearCalibration(0.0, 1.0 / scaling.ANGLE_V_PER_DEG)


class RigEmulator:
    """The twin behind the fake boards.

    Parameters
    ----------
    board : FakeBoard
        The fake boards (device names as in `cfg`).
    cfg : RigConfig
        Channels, plumbing and angle source of the emulated rig.
    plant : Plant or None
        The twin (default: ``Plant()``, seed 0).
    pressure_sensors : (LinearCalibration, LinearCalibration) or None
        True laws (volts -> kPa) of the emulated sensors A and B; default nominal.
    angle_sensor : LinearCalibration or None
        True law (volts -> deg) of an AI angle channel; default nominal (0.05 V/deg).
    angle_bus : FakeBendLabsBus or None
        Fake I2C sensor to set to the plant's angle (``angle_source: i2c``).
    answer_timeout_s : float
        Gated mode: how long to wait for a sample's answer, s.
    """

    def __init__(self, board: FakeBoard, cfg: RigConfig, plant: Plant | None = None,
                 pressure_sensors: tuple | None = None,
                 angle_sensor: LinearCalibration | None = None,
                 angle_bus: FakeBendLabsBus | None = None, answer_timeout_s: float = 0.2) -> None:
        self.board, self.cfg = board, cfg
        self.plant = plant if plant is not None else Plant()
        self.pressure_sensors = pressure_sensors or (NOMINAL_PRESSURE_SENSOR,) * 2
        self.angle_sensor = angle_sensor or NOMINAL_ANGLE_SENSOR
        self.angle_bus = angle_bus
        self.answer_timeout_s = answer_timeout_s
        self.steps = 0
        self.late_answers = 0            # gated: samples stepped with held volts
        self.valve_volts = (np.nan, np.nan)   # the commands of the newest step, V
        self.unseen = 0                  # free running: latches not seen one by one
        self._ai = self.plant.read()[0]
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._ready = None

    @property
    def angle_deg(self) -> float:
        """The plant's true angle now, deg."""
        return float(self.plant.state.angle_deg[0])

    @property
    def pressure_kpa(self) -> tuple:
        """The plant's true gauge pressures of A and B now, kPa."""
        return float(self.plant.state.p_a_kpa[0]), float(self.plant.state.p_b_kpa[0])

    def write_inputs(self) -> None:
        """Put the plant's newest sensor readings on the fake AI board (and I2C sensor)."""
        v_angle, v_a, v_b = (float(v) for v in self._ai)
        volts = {}
        for ch, v, sensor in ((self.cfg.ai_channel_pressure_a, v_a, self.pressure_sensors[0]),
                              (self.cfg.ai_channel_pressure_b, v_b, self.pressure_sensors[1])):
            volts[ch] = sensor.raw(float(scaling.volts_to_pressure_kpa(v)))
        angle = float(scaling.volts_to_angle_deg(v_angle))
        if self.cfg.angle_source == 'ai':
            volts[self.cfg.ai_channel_angle] = self.angle_sensor.raw(angle)
        if self.angle_bus is not None:
            self.angle_bus.angle_deg = angle
        self.board.set_ai(self.cfg.ai_device, volts)

    def step(self) -> None:
        """One sample: the AO volts in, one plant step, the AI volts out."""
        ao = self.board.ao(self.cfg.ao_device)
        a, b = self.cfg.ao_channels
        self.valve_volts = self.cfg.command_volts((ao[a], ao[b]))
        self._ai = self.plant.step(np.array([self.valve_volts]))[0]
        self.steps += 1
        self.write_inputs()

    # --- pacing ---------------------------------------------------------------------------
    def start(self, gated: bool = False, ready=None) -> None:
        """Run in a thread, free running or gated (module docstring; `ready`: gated only)."""
        self.write_inputs()
        self._stop.clear()
        self._ready = ready
        if gated:
            self.board.gate(self.cfg.ai_device)
        target = self._run_gated if gated else self._run_free
        self._thread = threading.Thread(target=target, name='rig-emulator', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread; a gated clock is released (free running again)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self.board.gate(self.cfg.ai_device, False)

    def _wait(self, condition, timeout_s):
        end = time.monotonic() + timeout_s
        while not condition():
            if self._stop.is_set() or time.monotonic() > end:
                return False
            time.sleep(5e-5)
        return True

    def _run_free(self):
        dev = self.cfg.ai_device
        seen = self.board.latches(dev)
        while not self._stop.is_set():
            if self._wait(lambda: self.board.latches(dev) > seen, 0.1):
                latches = self.board.latches(dev)
                self.unseen += latches - seen - 1
                seen = latches
                self.step()

    def _run_gated(self):
        ai, ao = self.cfg.ai_device, self.cfg.ao_device
        permitted = False
        while not self._stop.is_set():
            if not permitted:
                if self._ready is not None and not self._wait(self._ready,
                                                              self.answer_timeout_s):
                    if self._stop.is_set():
                        break
                    self.late_answers += 1
                seen, writes = self.board.latches(ai), self.board.ao_writes(ao)
                self.board.permit(ai)
                permitted = True
            if not self._wait(lambda: self.board.latches(ai) > seen, 0.1):
                continue                 # the clock is stopped or not started yet
            permitted = False
            if not self._wait(lambda: self.board.ao_writes(ao) > writes, self.answer_timeout_s):
                if self._stop.is_set():
                    break
                self.late_answers += 1
            self.step()
