"""`ContecBackend`: the real rig's `DaqBackend` on the Contec AI-1616L-LPE / AO-1608L-LPE boards.

Sampling (``rig.sampling``):

- ``board_clock`` (default): the AI board's internal sampling clock at the driver's rate
  (500 Hz: ``AioSetAiSamplingClock(id, 2000.0)`` us), FIFO memory, software start, stop by
  command, one event per sample set.  libcaio calls back on its own thread; the callback
  drains the FIFO and processes the newest set.  More than one set waiting means samples were
  missed: they are counted (``overrun``), and ``max_backlog_samples`` at once trips the rig.
  The board's overflow, sampling-clock and A/D errors (events and status bits) trip it for good;
- ``software``: ``AioMultiAiEx`` on a monotonic absolute-time loop in a thread of its own;
  periods it wakes too late for are skipped and counted as overruns.

A monitor thread trips the rig when no sample was processed for ``clock_timeout_samples``
periods: ``overrun`` if sample sets are waiting in the FIFO (the sampling thread is stuck, e.g.
in the driver's ``on_sample()``) or in software timing, ``clock_stopped`` otherwise; and when
the guardian died.  Before the first sample set it waits ``first_sample_timeout_s`` instead
(never less than ``clock_timeout_samples`` periods): the board, or a late-starting thread, may
take longer than one timeout to deliver it, and a stopped clock is fatal.  Until then the rig
is disarmed (vented) and `arm` refuses: the sampling has not started.

Each sample: the pressure volts are calibrated per sensor, the angle is taken from its source
(`dualpam_drivers.daq.angle`, with its age) or an AI channel, the trips are checked
(`rig_safety.RigSafety`) and, if one fires, the valves are vented at once, before the driver's
``on_sample()`` runs.  An exception in ``on_sample()`` trips the rig.  `read_inputs` gives the
driver the sample in the nominal scaling's volts (`analog_scaling`: the calibrated angle and
pressures mapped back through the nominal sensor laws), so the driver's sample check and
conversion work unchanged; `reading` holds the raw and calibrated values.

Outputs: `write_outputs` writes the commanded volts (clamped to the valve range, mapped through
the plumbing, `RigConfig.board_volts`) only while armed; otherwise, and by `vent`, the safe
volts.  Arming goes through `arm`, `disarm`, `estop` (the driver's services).  `close` stops
sampling, vents, releases the guardian and closes the boards, in that order.

Threads: ``on_sample()`` runs on the sampling thread (libcaio's or the software loop), while
the driver's command callbacks call `write_outputs` from its executor; AO writes and the
safety state are serialised by a lock here, the driver's own state is the driver's concern.
"""
import logging
import math
import threading
import time
from collections.abc import Callable

from dualpam_drivers import rig
from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_drivers.daq.angle.from_config import angle_source
from dualpam_drivers.daq.angle.source import AngleAge, AngleSource
from dualpam_drivers.daq.backend import ArmingBackend
from dualpam_drivers.daq.contec import caio as aio
from dualpam_drivers.daq.contec.guardian import Guardian
from dualpam_drivers.daq.rig_config import RigConfig
from dualpam_drivers.daq.rig_safety import ESTOP, TRIPPED, RigReading, RigSafety
from dualpam_drivers.errors import CommandError

__all__ = ['ContecBackend']

#: Sample sets taken from the FIFO per ``AioGetAiSamplingDataEx`` call.
_CHUNK = 64
#: Events the callback is registered for.
_EVENTS = aio.AIE_DATA_NUM | aio.AIE_OFERR | aio.AIE_SCERR | aio.AIE_ADERR
#: Board faults by callback message and by status bit.
_EVENT_FAULTS = {aio.AIOM_AIE_OFERR: ('fifo_overflow', 'the AI FIFO overflowed'),
                 aio.AIOM_AIE_SCERR: ('clock_error', 'the AI board reported a sampling '
                                      'clock error'),
                 aio.AIOM_AIE_ADERR: ('ad_error', 'the AI board reported an A/D error')}
_STATUS_FAULTS = ((aio.AIS_OFERR, 'fifo_overflow', 'AI status: FIFO overflow'),
                  (aio.AIS_SCERR, 'clock_error', 'AI status: sampling clock error'),
                  (aio.AIS_AIERR, 'ad_error', 'AI status: A/D conversion error'))


class ContecBackend(ArmingBackend):
    """The rig's boards, sensors, trips and guardian as an `ArmingBackend`.

    Parameters
    ----------
    cfg : RigConfig
        Wiring, calibration, trip limits (``rig.*`` parameters).
    sample_rate_hz : float
        The driver's sample rate, Hz.
    angle : AngleSource or None
        The angle source; by default the one `cfg` names (none for an AI channel).
    report : callable or None
        Called with each trip's message, once (default: this module's logger).
    env : dict or None
        Extra environment for the guardian (the fake board's in tests).
    """

    def __init__(self, cfg: RigConfig, sample_rate_hz: float, angle: AngleSource | None = None,
                 report: Callable[[str], None] | None = None, env: dict | None = None) -> None:
        super().__init__((cfg.safe_v, cfg.safe_v))
        self.cfg = cfg
        self.period_ns = int(round(1e9 / sample_rate_hz))
        self.safety = RigSafety(cfg)
        self._angle = angle if angle is not None or cfg.angle_source == 'ai' \
            else angle_source(cfg)
        self._angle_cal = cfg.angle_calibration
        self._p_cal = cfg.pressure_calibration
        self._report = report if report is not None else logging.getLogger(__name__).error
        self._env = env
        self._lock = threading.RLock()
        self._n_ai = max(ch for ch in cfg.ai_channels if ch is not None) + 1
        self._n_ao = max(cfg.ao_channels) + 1
        self._ai_buf = aio.float_array(self._n_ai * _CHUNK)
        self._ao_buf = aio.float_array(self._n_ao)
        self._caio: aio.Caio | None = None
        self._ai = self._ao = None
        self._guardian: Guardian | None = None
        self._on_sample: Callable[[], None] | None = None
        self._running = False
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._age = AngleAge()
        self._k = -1                     # index of the newest sample set
        self._t0_wall_ns = 0             # stamp origin (system time at the start), ns
        self._start_mono_ns = 0          # monotonic time sampling was started, ns
        self._last_mono_ns: int | None = None    # monotonic time of the newest sample, ns
        self._first_after_ns: int | None = None  # the start -> the first sample, ns
        self._latest = None
        self.reading: RigReading | None = None
        self.last_board_volts: tuple | None = None
        self.counts = {'samples': 0, 'overrun': 0, 'empty_event': 0, 'ao_writes': 0}

    # --- start ----------------------------------------------------------------------------
    def open(self, node: object, on_sample: Callable[[], None]) -> None:
        """Open both boards, write the safe volts, start the guardian, the angle source and
        sampling.  `node` is not used (the backend is pure).

        Raises
        ------
        CommandError
            For a library, board, channel or sensor that is not there (one line); anything
            opened so far is closed again, vented.
        """
        self._on_sample = on_sample
        try:
            self._open_boards()
            if self.cfg.guardian:
                self._guardian = Guardian(self.cfg.library, self.cfg.ao_device,
                                          aio.RANGES[self.cfg.ao_range],
                                          self._board_vector(self.cfg.safe_board_volts),
                                          env=self._env)
                self._guardian.start()
            if self._angle is not None:
                self._angle.start()
            self._start_sampling()
        except Exception:
            self.close()
            raise

    def _open_boards(self):
        cfg = self.cfg
        self._caio = aio.Caio(cfg.library)
        self._ao = self._caio.init(cfg.ao_device)
        if self._caio.max_channels(self._ao, output=True) < self._n_ao:
            raise CommandError(f'{cfg.ao_device} has fewer than {self._n_ao} AO channels')
        self._caio.set_ao_range_all(self._ao, aio.RANGES[cfg.ao_range])
        self._write_board(cfg.safe_board_volts)
        self._ai = self._caio.init(cfg.ai_device)
        if self._caio.max_channels(self._ai, output=False) < self._n_ai:
            raise CommandError(f'{cfg.ai_device} has fewer than {self._n_ai} AI channels')
        self._caio.reset_device(self._ai)
        self._caio.set_ai_channels(self._ai, self._n_ai)
        self._caio.set_ai_range_all(self._ai, aio.RANGES[cfg.ai_range])

    def _start_sampling(self):
        self._stop.clear()
        self._t0_wall_ns = time.time_ns()
        self._start_mono_ns = time.monotonic_ns()
        self._last_mono_ns = self._first_after_ns = None
        self._running = True
        if self.cfg.sampling == 'board_clock':
            self._caio.configure_clocked_ai(self._ai, self.period_ns * 1e-3)
            self._caio.set_ai_callback(self._ai, self._on_event, _EVENTS)
            self._caio.reset_ai_memory(self._ai)
            self._t0_wall_ns = time.time_ns()
            self._start_mono_ns = time.monotonic_ns()
            self._caio.start_ai(self._ai)
        else:
            self._spawn(self._software_loop, 'contec-software-clock')
        self._spawn(self._monitor, 'contec-monitor')

    def _spawn(self, target, name):
        thread = threading.Thread(target=target, name=name, daemon=True)
        thread.start()
        self._threads.append(thread)

    # --- sampling -------------------------------------------------------------------------
    def _on_event(self, dev_id, event, w_param, l_param, param):
        """libcaio's callback (its thread): one message per call."""
        try:
            if event == aio.AIOM_AIE_DATA_NUM:
                self._board_sample()
            elif event in _EVENT_FAULTS:
                self._fault(*_EVENT_FAULTS[event])
        except aio.CaioError as exc:
            self._fault('board_error', str(exc))
        except Exception as exc:         # never let an exception back into libcaio
            self._fault('sampling_exception', f'{type(exc).__name__}: {exc}')
        return 0

    def _board_sample(self):
        caio, ai = self._caio, self._ai
        waiting = caio.ai_sampling_count(ai)
        if waiting <= 0:
            self.counts['empty_event'] += 1
            return
        got, last = 0, 0
        while waiting > 0:
            n = caio.ai_sampling_data(ai, min(waiting, _CHUNK), self._ai_buf)
            if n <= 0:
                break
            got, last, waiting = got + n, n - 1, waiting - n
        status = caio.ai_status(ai)
        for bit, kind, detail in _STATUS_FAULTS:
            # the status bit backs up a lost event: a fault its event already latched is
            # the same fault, not a second one
            if status & bit and self.safety.fatal_kind != kind:
                self._fault(kind, detail)
        if got == 0:
            return
        self._k += got
        self._late(got - 1)
        base = last * self._n_ai
        self._process(self._t0_wall_ns + (self._k + 1) * self.period_ns,
                      self._ai_buf[base:base + self._n_ai])

    def _software_loop(self):
        data = aio.float_array(self._n_ai)
        t0 = time.monotonic_ns()
        self._t0_wall_ns = time.time_ns()
        k = 0
        while not self._stop.is_set():
            deadline = t0 + k * self.period_ns
            wait = deadline - time.monotonic_ns()
            if wait > 0:
                self._stop.wait(wait * 1e-9)
                if self._stop.is_set():
                    break
            missed = (time.monotonic_ns() - deadline) // self.period_ns
            if missed > 0:
                k += missed
                self._late(missed)
            try:
                self._caio.multi_ai(self._ai, data)
                self._k = k
                self._process(self._t0_wall_ns + k * self.period_ns, data[:])
            except aio.CaioError as exc:
                self._fault('board_error', str(exc))
            except Exception as exc:
                self._fault('sampling_exception', f'{type(exc).__name__}: {exc}')
            k += 1

    def _late(self, missed):
        if missed <= 0:
            return
        self.counts['overrun'] += missed
        if missed + 1 >= self.cfg.max_backlog_samples:
            self._fault('overrun', f'{missed + 1} sample sets waited at once (limit '
                                   f'{self.cfg.max_backlog_samples}): the driver fell behind')

    def _process(self, stamp_ns, raw):
        now = time.monotonic_ns()
        if self._last_mono_ns is None:
            self._first_after_ns = now - self._start_mono_ns
        self._last_mono_ns = now
        ch_a, ch_b, ch_angle = self.cfg.ai_channels
        v_a, v_b = float(raw[ch_a]), float(raw[ch_b])
        p_a, p_b = self._p_cal[0].value(v_a), self._p_cal[1].value(v_b)
        if ch_angle is not None:
            angle, new = self._angle_cal.value(float(raw[ch_angle])), True
        else:
            sample = self._angle.latest()
            new = self._age.update(sample, now)
            angle = math.nan if sample is None else self._angle_cal.value(sample.raw)
        reading = RigReading((v_a, v_b), (p_a, p_b), angle, new)
        with self._lock:
            self.reading = reading
            self.counts['samples'] += 1
            message = self.safety.check(reading)
            if message is not None:
                self._write_board(self.cfg.safe_board_volts)
            self._latest = (stamp_ns, (float(scaling.angle_deg_to_volts(angle)),
                                       float(scaling.pressure_kpa_to_volts(p_a)),
                                       float(scaling.pressure_kpa_to_volts(p_b))))
        if message is not None:
            self._report(f'rig trip {message}; valves at safe_v until re-armed')
        try:
            self._on_sample()
        except Exception as exc:
            self._fault('sampling_exception', f'{type(exc).__name__}: {exc}')

    @property
    def first_sample_timeout_ns(self) -> int:
        """How long the monitor waits for the first sample set after the start, ns:
        ``first_sample_timeout_s``, never less than ``clock_timeout_samples`` periods."""
        return max(self.cfg.clock_timeout_samples * self.period_ns,
                   int(round(self.cfg.first_sample_timeout_s * 1e9)))

    def _monitor(self):
        timeout_ns = self.cfg.clock_timeout_samples * self.period_ns
        first_ns = self.first_sample_timeout_ns
        reported = None                  # the silence reported: (first?, since when)
        while not self._stop.wait(timeout_ns * 0.25e-9):
            last = self._last_mono_ns
            first = last is None
            since = self._start_mono_ns if first else last
            silent = time.monotonic_ns() - since
            if silent > (first_ns if first else timeout_ns) and reported != (first, since):
                reported = (first, since)
                self._silence(silent, first)
            if self._guardian is not None and not self._guardian.alive() \
                    and self.safety.fatal is None:
                self._fault('guardian_lost', f'exit code {self._guardian.returncode}')

    def _silence(self, silent_ns, first):
        """No sample processed for `silent_ns` (since the start if `first`): a stuck sampling
        thread if sets are waiting (or in software timing), else a stopped clock."""
        waiting = 0
        if self.cfg.sampling == 'board_clock':
            try:
                waiting = self._caio.ai_sampling_count(self._ai)
            except aio.CaioError as exc:
                self._fault('board_error', str(exc))
                return
        ms = silent_ns * 1e-6
        if first:
            within = f'no first sample within {self.first_sample_timeout_ns * 1e-9:g} s'
            stuck = f'{within} of the start ({waiting} sets waiting): the sampling thread is ' \
                    'stuck'
            stopped = f'{within} of the start: the AI board\'s clock did not start'
        else:
            stuck = f'no sample processed for {ms:.1f} ms ({waiting} sets waiting): the ' \
                    'sampling thread is stuck'
            stopped = f'no sample for {ms:.1f} ms'
        if waiting > 0 or self.cfg.sampling == 'software':
            self._fault('overrun', stuck)
        else:
            self._fault('clock_stopped', stopped)

    # --- trips and arming -----------------------------------------------------------------
    def _fault(self, kind, detail):
        with self._lock:
            message = self.safety.trip(kind, detail)
            self._vent_board()
        if message is not None:
            self._report(f'rig trip {message}; valves at safe_v until re-armed')
        return message

    def trip(self, kind: str, detail: str) -> str | None:
        """Trip the rig from outside (e.g. ``watchdog``): vent, latch, report once; the
        message reported, or None when it changed nothing (an unarmed rig: counted)."""
        return self._fault(kind, detail)

    @property
    def arming_state(self) -> str:
        """``disarmed``, ``armed``, ``tripped`` or ``estop``."""
        return self.safety.state

    @property
    def trip_reason(self) -> str | None:
        """Why the valves are latched at safe_v (tripped or estop), else None."""
        return self.safety.reason if self.safety.state in (TRIPPED, ESTOP) else None

    def arm(self) -> tuple[bool, str]:
        """Arm if sampling has started and every sensor reads in range; ``(armed, message)``."""
        with self._lock:
            if self._last_mono_ns is None and self.safety.fatal is None:
                return False, self._not_started()
            return self.safety.arm()

    def _not_started(self):
        if not self._running:
            return 'not armed: the sampling has not started (the boards are not open)'
        waited = (time.monotonic_ns() - self._start_mono_ns) * 1e-9
        return (f'not armed: the sampling has not started: no sample set yet, {waited:.2f} s '
                f'after the start (start-up grace {self.first_sample_timeout_ns * 1e-9:g} s)')

    def disarm(self) -> str:
        """Valves to safe_v (armed -> disarmed)."""
        with self._lock:
            message = self.safety.disarm()
            self._vent_board()
        return message

    def estop(self) -> str:
        """Valves to safe_v, latched until re-armed."""
        with self._lock:
            message = self.safety.estop()
            self._vent_board()
        return message

    # --- DaqBackend -----------------------------------------------------------------------
    def read_inputs(self) -> tuple[int, tuple[float, float, float]] | None:
        """The newest sample, in the nominal scaling's volts (see the module docstring)."""
        return self._latest

    def write_outputs(self, stamp_ns: int, volts: tuple[float, float]) -> None:
        """Write the valve commands ``(v_a, v_b)`` [V] if armed; else the safe volts (nothing
        once closed)."""
        with self._lock:
            if self._ao is None:
                return
            if not self.safety.live:
                self._vent_board()
                return
            cmd = []
            for v in volts:
                v = float(v)
                if not math.isfinite(v):
                    v = self.cfg.safe_v
                cmd.append(min(max(v, rig.VALVE_MIN_V), rig.VALVE_MAX_V))
            self._write_checked(self.cfg.board_volts(tuple(cmd)))

    def vent(self, stamp_ns: int) -> None:
        """Write the safe volts (whatever the arming state)."""
        with self._lock:
            self._vent_board()

    def _vent_board(self):
        if self._caio is not None and self._ao is not None:
            self._write_checked(self.cfg.safe_board_volts)

    def _write_checked(self, board):
        try:
            self._write_board(board)
        except aio.CaioError as exc:
            message = self.safety.trip('board_error', str(exc))
            if message is not None:
                self._report(f'rig trip {message}; the AO board did not take the write')

    def _board_vector(self, board):
        vec = [0.0] * self._n_ao
        for ch, v in zip(self.cfg.ao_channels, board):
            vec[ch] = v
        return vec

    def _write_board(self, board):
        for i, v in enumerate(self._board_vector(board)):
            self._ao_buf[i] = v
        self._caio.multi_ao(self._ao, self._ao_buf)
        self.counts['ao_writes'] += 1
        self.last_board_volts = tuple(board)

    def close(self) -> None:
        """Stop sampling, vent, release the guardian, close the boards (in that order)."""
        self._stop.set()
        if self._caio is not None and self._ai is not None and self._running \
                and self.cfg.sampling == 'board_clock':
            try:
                self._caio.stop_ai(self._ai)
            except aio.CaioError as exc:
                self._report(f'rig: stopping the AI board: {exc}')
        self._running = False
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._threads = []
        vented = False
        if self._caio is not None and self._ao is not None:
            try:
                with self._lock:
                    self._write_board(self.cfg.safe_board_volts)
                vented = True
            except aio.CaioError as exc:
                self._report(f'rig: venting at close failed ({exc}): the guardian vents')
        if self._guardian is not None:
            if vented:
                self._guardian.release()
            else:
                self._guardian.abandon()
            self._guardian = None
        for dev in (self._ai, self._ao):
            if dev is not None and self._caio is not None:
                try:
                    self._caio.exit(dev)
                except aio.CaioError as exc:
                    self._report(f'rig: closing a board: {exc}')
        self._ai = self._ao = None
        if self._angle is not None:
            self._angle.stop()

    # --- diagnostics ----------------------------------------------------------------------
    def diagnostics(self) -> dict:
        """Counts, arming state, trip counts, the start -> first sample time (ms, NaN
        before it) and the angle's age (ms), for the driver's diagnostics."""
        with self._lock:
            out = dict(self.counts)
            first = self._first_after_ns
            out['first_sample_ms'] = math.nan if first is None else first * 1e-6
            out.update(self.safety.summary())
        if self._angle is not None:
            out.update(self._age.summary())
            out.update({f'angle_errors.{k}': n for k, n in self._angle.errors.items()})
            out['angle_reader'] = self._angle.failure or 'running'
        out['guardian'] = self._guardian is not None and self._guardian.alive()
        return out
