"""`ContecBackend` end to end against the fake board (ctypes, libcaio's callback thread, the
calibration, the trips), with a small pure-Python stand-in for the driver; no ROS.

The fake board's clock is gated one tick at a time where a test needs to know exactly which
sample it is looking at, and free running where the point is the clock itself (stopped,
backlog).  Expected values are worked out by hand from the calibration laws.
"""
import math
import threading
import time

import pytest

from dualpam_drivers.daq import rig_safety as rs
from dualpam_drivers.daq.angle.i2c_sensor import BendLabsI2c
from dualpam_drivers.daq.contec.backend import ContecBackend
from dualpam_drivers.daq.contec.caio import CaioError
from dualpam_drivers.daq.rig_config import SPECS, RigConfig
from dualpam_drivers.errors import CommandError
from dualpam_drivers.parameters import defaults
from dualpam_sim.rig_emulator.fake_i2c import FakeBendLabsBus

AI, AO = 'AIO000', 'AIO001'
PERIOD_NS = 2_000_000


@pytest.fixture
def board(board):
    """The fake board with every sensor reading in range."""
    board.set_ai(AI, {0: 1.4, 1: 1.2, 2: 1.5})       # 100 kPa, 50 kPa, 30 deg: all in range
    return board


def config(board, **rig):
    values = defaults(SPECS)
    # the clock and backlog trips are relaxed except where a test is about them: a gated
    # clock is silent between ticks, and a loaded machine may stall the sampling thread
    values.update({'rig.library': str(board.library), 'rig.guardian': False,
                   'rig.angle_source': 'ai', 'rig.angle_cal_raw_2': 4.5,   # 0.05 V/deg
                   'rig.angle_cal_deg_2': 90.0, 'rig.clock_timeout_samples': 10000,
                   'rig.max_backlog_samples': 1000})
    values.update({f'rig.{k}': v for k, v in rig.items()})
    return RigConfig.from_values(values)


class Driver:
    """Stands in for the driver node: keeps every sample, answers with `answer` if given."""

    def __init__(self, backend, answer=None, hook=None):
        self.backend, self.answer, self.hook = backend, answer, hook
        self.samples, self.ao_seen = [], []
        self.event = threading.Event()

    def on_sample(self):
        sample = self.backend.read_inputs()
        self.samples.append(sample)
        if self.hook is not None:
            self.hook(self)
        if self.answer is not None:
            self.backend.write_outputs(sample[0], self.answer)
        self.event.set()


@pytest.fixture
def rig(board):
    """``make(answer=None, hook=None, gated=True, angle=None, **rig)`` -> (backend, driver,
    reports); everything made is closed afterwards."""
    made = []

    def make(answer=None, hook=None, gated=True, angle=None, **rig_values):
        reports = []
        backend = ContecBackend(config(board, **rig_values), 500.0, angle=angle,
                                report=reports.append)
        driver = Driver(backend, answer, hook)
        if gated:
            board.gate(AI)
        backend.open(None, driver.on_sample)
        made.append(backend)
        return backend, driver, reports

    yield make
    for backend in made:
        backend.close()


def tick(board, driver, volts=None, n=1):
    """Let the gated clock latch `n` sets (with inputs `volts` first); wait for each."""
    if volts is not None:
        board.set_ai(AI, volts)
    for _ in range(n):
        driver.event.clear()
        board.permit(AI)
        assert driver.event.wait(5.0), 'no sample'


def test_samples_are_calibrated_and_stamped_by_the_board_clock(board, rig):
    # sensor A reads 1.1 V at 0 kPa and 240 kPa/V: 200 kPa is 1.1 + 200 / 240 V
    backend, driver, _ = rig(pressure_a_offset_v=1.1, pressure_a_kpa_per_v=240.0)
    tick(board, driver, {0: 1.1 + 200 / 240, 1: 1.4, 2: 1.5}, n=3)
    stamps = [s[0] for s in driver.samples]
    assert [b - a for a, b in zip(stamps, stamps[1:])] == [PERIOD_NS, PERIOD_NS]
    assert abs(stamps[0] - time.time_ns()) < 5e9          # system time, as the wire wants
    _, (v_angle, v_a, v_b) = driver.samples[-1]
    # the driver sees the nominal laws' volts: 30 deg -> 1.5 V, 200 kPa -> 1.8 V, 100 -> 1.4
    assert (v_angle, v_a, v_b) == (pytest.approx(1.5, abs=2e-3), pytest.approx(1.8, abs=2e-3),
                                   pytest.approx(1.4, abs=2e-3))
    r = backend.reading
    assert r.pressure_kpa == (pytest.approx(200.0, abs=0.1), pytest.approx(100.0, abs=0.1))
    assert r.angle_deg == pytest.approx(30.0, abs=0.01) and r.angle_new
    assert backend.counts['samples'] == 3 and backend.counts['overrun'] == 0


def test_valves_follow_commands_only_while_armed(board, rig):
    backend, driver, _ = rig(answer=(6.0, 7.0), valve_b_reversed=True)
    # B vents at 10 V on its port: the top code of +-10 V, 10 V - 20 V / 65536
    safe = pytest.approx((0.0, 10.0), abs=4e-4)
    tick(board, driver)
    assert board.ao(AO)[:2] == safe and backend.safety.state == rs.DISARMED
    ok, message = backend.arm()
    assert ok, message
    tick(board, driver)
    assert board.ao(AO)[:2] == (pytest.approx(6.0, abs=3e-4), pytest.approx(3.0, abs=3e-4))
    driver.answer = (12.0, float('nan'))                  # clamped; non-finite -> safe_v
    tick(board, driver)
    assert board.ao(AO)[:2] == pytest.approx((10.0, 10.0), abs=4e-4)
    backend.disarm()
    assert board.ao(AO)[:2] == safe
    driver.answer = (6.0, 7.0)
    tick(board, driver)
    assert board.ao(AO)[:2] == safe


def test_a_trip_vents_before_the_driver_sees_the_sample_and_says_why_once(board, rig):
    backend, driver, reports = rig(answer=(8.0, 2.0),
                                   hook=lambda d: d.ao_seen.append(board.ao(AO)[:2]))
    tick(board, driver)
    assert backend.arm()[0]
    tick(board, driver)
    assert board.ao(AO)[:2] == (pytest.approx(8.0, abs=3e-4), pytest.approx(2.0, abs=3e-4))
    tick(board, driver, {0: 4.1}, n=3)                    # (4.1 - 1) * 250 = 775 kPa
    assert driver.ao_seen[2] == (0.0, 0.0)                # vented before on_sample ran
    assert board.ao(AO)[:2] == (0.0, 0.0)                 # and stays so: not armed
    assert len(reports) == 1
    assert reports[0].startswith('rig trip overpressure: PAM A at 775.0 kPa')
    assert backend.safety.state == rs.TRIPPED
    ok, why = backend.arm()
    assert not ok and 'PAM A at 775.0 kPa' in why
    tick(board, driver, {0: 1.4})
    assert backend.arm()[0]


def test_a_broken_wire_trips(board, rig):
    backend, driver, reports = rig(answer=(6.0, 6.0))
    tick(board, driver)
    backend.arm()
    tick(board, driver, {1: 0.0})
    assert reports == ['rig trip pressure_sensor: pressure sensor B reads 0.000 V, outside '
                       '0.75-5.25 V (broken wire or no supply?); valves at safe_v until re-armed']
    assert board.ao(AO)[:2] == (0.0, 0.0)


def test_an_exception_in_the_sampling_callback_trips_and_sampling_goes_on(board, rig):
    def boom(d):
        if len(d.samples) == 3:
            raise RuntimeError('bug in a loop')

    backend, driver, reports = rig(answer=(7.0, 7.0), hook=boom)
    tick(board, driver)
    backend.arm()
    tick(board, driver)
    assert board.wait(lambda: backend.safety.state == rs.ARMED)
    driver.event.clear()
    board.permit(AI)
    assert board.wait(lambda: reports)
    assert reports == ['rig trip sampling_exception: RuntimeError: bug in a loop; '
                       'valves at safe_v until re-armed']
    assert backend.safety.state == rs.TRIPPED
    assert board.ao(AO)[:2] == (0.0, 0.0)
    tick(board, driver)
    assert len(driver.samples) == 4


def test_a_stopped_clock_trips_for_good(board, rig):
    backend, driver, reports = rig(answer=(7.0, 7.0), gated=False, clock_timeout_samples=10)
    assert driver.event.wait(5.0)
    assert backend.arm()[0]
    board.stop_clock(AI)
    assert board.wait(lambda: reports, timeout_s=10.0)
    assert reports[0].startswith('rig trip clock_stopped: no sample for ')
    assert board.ao(AO)[:2] == (0.0, 0.0)
    board.stop_clock(AI, False)
    assert not backend.arm()[0]                           # board faults latch for good


def test_a_late_first_sample_within_the_start_up_grace_does_not_trip(board, rig):
    # the gated clock holds the first set back 0.6 s: 300 periods, 6 x clock_timeout_samples
    # (50 periods, 0.1 s), well inside first_sample_timeout_s (30 s)
    backend, driver, reports = rig(answer=(7.0, 7.0), clock_timeout_samples=50,
                                   first_sample_timeout_s=30.0)
    time.sleep(0.6)
    ok, why = backend.arm()
    assert not ok and why.startswith('not armed: the sampling has not started: no sample set ')
    assert reports == [] and backend.safety.fatal is None and backend.counts['samples'] == 0
    diag = backend.diagnostics()
    assert diag['trips.clock_stopped'] == 0 and math.isnan(diag['first_sample_ms'])
    assert board.ao(AO)[:2] == (0.0, 0.0)                # vented while waiting
    board.gate(AI, False)                                 # the clock runs from now
    assert driver.event.wait(5.0)
    assert backend.diagnostics()['first_sample_ms'] >= 600.0   # held back at least 0.6 s
    ok, why = backend.arm()
    assert ok, why
    assert board.wait(lambda: board.ao(AO)[0] == pytest.approx(7.0, abs=3e-4))
    # once sampling has run, a stop trips after clock_timeout_samples (0.1 s): within the
    # 10 s waited here, a third of the 30 s grace
    board.stop_clock(AI)
    assert board.wait(lambda: reports, timeout_s=10.0)
    assert reports[0].startswith('rig trip clock_stopped: no sample for ')
    assert board.ao(AO)[:2] == (0.0, 0.0)
    assert not backend.arm()[0]


def test_no_first_sample_within_the_grace_is_a_stopped_clock_for_good(board, rig):
    t_open = time.monotonic()
    backend, driver, reports = rig(answer=(7.0, 7.0), clock_timeout_samples=10,
                                   first_sample_timeout_s=0.2)   # the gated clock never ticks
    assert board.wait(lambda: reports, timeout_s=10.0)
    assert time.monotonic() - t_open >= 0.2               # not before the grace
    assert reports == ["rig trip clock_stopped: no first sample within 0.2 s of the start: the "
                       "AI board's clock did not start; valves at safe_v until re-armed"]
    assert board.ao(AO)[:2] == (0.0, 0.0)
    board.gate(AI, False)                                 # samples in range come later
    assert driver.event.wait(5.0)
    ok, why = backend.arm()
    assert not ok and why.startswith('not armed: clock_stopped: no first sample within 0.2 s')
    assert why.endswith('(restart the driver)')


def test_the_grace_is_never_shorter_than_the_clock_timeout(board):
    # 1000 periods of 2 ms = 2 s > first_sample_timeout_s 1 s; 10 periods = 20 ms < 1 s
    assert ContecBackend(config(board, clock_timeout_samples=1000, first_sample_timeout_s=1.0),
                         500.0).first_sample_timeout_ns == 2_000_000_000
    assert ContecBackend(config(board, clock_timeout_samples=10, first_sample_timeout_s=1.0),
                         500.0).first_sample_timeout_ns == 1_000_000_000


def test_software_timing_waits_the_grace_for_a_late_sampling_thread(board, rig, monkeypatch):
    release = threading.Event()
    original = ContecBackend._software_loop

    def late_start(self):
        release.wait(10.0)                                # the thread is scheduled late
        original(self)

    monkeypatch.setattr(ContecBackend, '_software_loop', late_start)
    backend, driver, reports = rig(answer=(6.0, 6.0), gated=False, sampling='software',
                                   clock_timeout_samples=10, first_sample_timeout_s=30.0)
    time.sleep(0.3)                                       # 150 periods, 15 x the timeout
    ok, why = backend.arm()
    assert not ok and why.startswith('not armed: the sampling has not started')
    assert backend.diagnostics()['trips.overrun'] == 0 and reports == []
    release.set()
    assert board.wait(lambda: len(driver.samples) >= 3)
    ok, why = backend.arm()
    assert ok, why


def test_software_timing_that_never_starts_counts_an_overrun_and_stays_unarmed(
        board, rig, monkeypatch):
    release = threading.Event()
    original = ContecBackend._software_loop

    def late_start(self):
        release.wait(10.0)
        original(self)

    monkeypatch.setattr(ContecBackend, '_software_loop', late_start)
    backend, driver, _ = rig(answer=(6.0, 6.0), gated=False, sampling='software',
                             clock_timeout_samples=10, first_sample_timeout_s=0.2)
    assert board.wait(lambda: backend.diagnostics()['trips.overrun'] == 1, timeout_s=10.0)
    assert backend.safety.fatal is None                   # our thread, not the board
    ok, why = backend.arm()
    assert not ok and why.startswith('not armed: the sampling has not started')
    release.set()
    assert board.wait(lambda: len(driver.samples) >= 3)
    ok, why = backend.arm()
    assert ok, why


@pytest.mark.parametrize('fault, kind', [('overflow', 'fifo_overflow'),
                                         ('clock_error', 'clock_error')])
def test_board_errors_trip_for_good(board, rig, fault, kind):
    backend, driver, reports = rig(answer=(7.0, 7.0))
    tick(board, driver)
    backend.arm()
    getattr(board, fault)(AI)
    board.permit(AI)
    assert board.wait(lambda: reports)
    assert reports[0].startswith(f'rig trip {kind}: ')
    assert backend.diagnostics()[f'trips.{kind}'] >= 1
    ok, why = backend.arm()
    assert not ok and 'restart the driver' in why


def test_a_driver_that_falls_behind_trips_overrun(board, rig):
    def stall(d):
        if len(d.samples) == 20:
            time.sleep(0.05)                              # 25 periods

    # the clock bound well above the stall: on a loaded machine the fake clock itself can
    # pause for tens of ms, which would (rightly) trip clock_stopped first
    backend, driver, reports = rig(answer=(7.0, 7.0), hook=stall, gated=False,
                                   max_backlog_samples=5, clock_timeout_samples=100)
    assert driver.event.wait(5.0)
    backend.arm()
    assert board.wait(lambda: reports, timeout_s=10.0)
    assert reports[0].startswith('rig trip overrun: ')    # by the monitor or the callback
    assert board.wait(lambda: backend.counts['overrun'] >= 4 and len(driver.samples) >= 22)
    stamps = [s[0] for s in driver.samples[19:22]]
    assert (stamps[1] - stamps[0]) % PERIOD_NS == 0 and stamps[1] - stamps[0] > PERIOD_NS
    assert backend.arm()[0]                               # not a board fault: re-armable


def test_a_failed_output_write_trips(board, rig):
    backend, driver, reports = rig(answer=(7.0, 7.0))
    tick(board, driver)
    backend.arm()
    board.inject('AioMultiAoEx', 555, count=1)
    tick(board, driver)
    assert reports[0].startswith('rig trip board_error: AioMultiAoEx failed with code 555')
    assert board.ao(AO)[:2] == (0.0, 0.0)                # the vent after it went through


def test_software_timed_fallback(board, rig):
    backend, driver, reports = rig(answer=(6.0, 6.0), gated=False, sampling='software')
    assert board.wait(lambda: len(driver.samples) >= 20)
    stamps = [s[0] for s in list(driver.samples)[:20]]
    assert all((b - a) % PERIOD_NS == 0 and b > a for a, b in zip(stamps, stamps[1:]))
    assert backend.arm()[0]
    assert board.wait(lambda: board.ao(AO)[0] == pytest.approx(6.0, abs=3e-4))
    board.set_ai(AI, {0: 4.2})                            # 800 kPa
    assert board.wait(lambda: reports)
    assert reports[0].startswith('rig trip overpressure: PAM A at 800.0 kPa')
    assert board.ao(AO)[:2] == (0.0, 0.0)


def test_angle_over_i2c_with_its_age_and_a_stale_trip(board, rig):
    bus = FakeBendLabsBus()
    bus.angle_deg = 25.0
    backend, driver, reports = rig(answer=(6.0, 6.0), gated=False, angle_source='i2c',
                                   angle=BendLabsI2c(bus), angle_cal_raw_2=90.0)
    assert board.wait(lambda: backend.reading is not None and backend.reading.angle_new)
    assert backend.reading.angle_deg == 25.0
    assert driver.samples[-1][1][0] == pytest.approx(25.0 * 0.05)   # nominal volts
    assert backend.arm()[0]
    diag = backend.diagnostics()
    assert 0.0 <= diag['angle_age_ms'] < 1000.0 and diag['angle_samples'] > 0
    bus.io_error = True                                   # cable pulled
    assert board.wait(lambda: reports)
    assert reports[0] == ('rig trip angle_stale: no new angle sample for 10 samples; '
                          'valves at safe_v until re-armed')
    assert backend.diagnostics()['angle_errors.io_error'] > 0


def test_close_stops_vents_and_closes_the_boards(board, rig):
    backend, driver, _ = rig(answer=(7.0, 7.0))
    tick(board, driver)
    backend.arm()
    tick(board, driver)
    assert board.ao(AO)[0] == pytest.approx(7.0, abs=3e-4)
    backend.close()
    assert board.ao(AO)[:2] == (0.0, 0.0)
    assert board.dev(AI).open_count == 0 and board.dev(AO).open_count == 0
    assert not board.dev(AI).ai_running


def test_open_fails_in_one_line_and_leaves_nothing_open(board):
    backend = ContecBackend(config(board, ai_device='AIO007'), 500.0)
    with pytest.raises(CaioError) as err:
        backend.open(None, lambda: None)
    assert isinstance(err.value, CommandError) and '\n' not in str(err.value)
    assert 'AioInit (AIO007) failed' in str(err.value)
    assert board.dev(AO).open_count == 0
    assert board.ao(AO)[:2] == (0.0, 0.0) and board.ao_writes(AO) >= 1   # it vented first


def test_rig_check_reads_every_channel_and_leaves_the_valves_vented(board, tmp_path, capsys):
    import argparse

    import yaml

    from dualpam_bringup import rig_check
    board.set_ai(AI, {0: 1.8, 1: 0.2, 2: 1.5, 7: -2.5})   # 200 kPa, B's wire broken, 30 deg
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump({'/daq_driver': {'ros__parameters': {'rig': {
        'library': str(board.library), 'angle_source': 'ai', 'angle_cal_raw_2': 4.5}}}}))
    code = rig_check.run(argparse.Namespace(config=str(path), samples=5))
    out = capsys.readouterr().out
    assert code == 1
    rows = {line.split('|')[1].strip(): [c.strip() for c in line.split('|')[2:-1]]
            for line in out.splitlines() if line.startswith('| AI')}
    assert len(rows) == 16                                 # every channel of the AI board
    assert rows['AI0'][0] == 'pressure A' and rows['AI0'][4:6] == ['200.0', 'kPa']
    assert rows['AI0'][6] == 'ok'
    assert rows['AI1'][6].startswith('TRIP')
    assert rows['AI2'][4:7] == ['30.00', 'deg', 'ok']
    assert float(rows['AI7'][1]) == pytest.approx(-2.5, abs=1e-3) and rows['AI7'][0] == ''
    assert '1 wired channel(s) would trip' in out
    assert board.ao(AO)[:2] == (0.0, 0.0) and board.dev(AO).open_count == 0
