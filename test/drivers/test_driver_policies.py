"""The DAQ driver's policies, walked step by step without rclpy: the watchdog, the command
pairing (matching by stamp, clamping, one-sided answers, venting and resuming), the sample
check and the driver's settings."""
import math

import pytest

from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_drivers.daq.command_pairing import SHUT_DOWN, CommandPairing, Outcome, Write
from dualpam_drivers.daq.driver_config import SPECS, DriverConfig
from dualpam_drivers.daq.sample_check import AI_RAIL_V, check_sample
from dualpam_drivers.daq.watchdog import Watchdog
from dualpam_drivers.parameters import defaults

T = 2_000_000                            # one sample, ns
MS = 1_000_000                           # ns
A, B = 0, 1
NOTHING = Outcome()
VENT = (0.0, 0.0)


def test_watchdog_ages_each_side_in_samples_taken_in():
    w = Watchdog(command_samples=3)
    assert w.expired(0) is None and w.command_age(A) == 0      # nothing before a sample
    w.sample(0, now_ns=5)                               # grace starts at the first sample
    assert (w.command_age(A), w.command_age(B)) == (1, 1)
    w.sample(2, now_ns=6)
    assert w.expired(6) is None                         # age 3 = the bound: fine
    w.sample(3, now_ns=7)
    assert w.expired(7) == 'no command from pam_a for 4 samples'
    w.command(A, 2)
    assert w.expired(7) == 'no command from pam_b for 4 samples'    # B is still silent
    w.command(B, 3)
    assert w.stale_commands() is None and w.command_age(A) == 1
    w.command(A, 1)                                     # an older answer changes nothing
    assert w.command_age(A) == 1
    assert w.stale_samples(10 ** 15) is None            # no sample timeout: never stale
    assert w.clock_check(10 ** 15) is None
    for bad in ({'command_samples': 0}, {'sample_timeout_ns': 0}, {'check_period_ns': -1}):
        with pytest.raises(ValueError):
            Watchdog(**{'command_samples': 3, **bad})


def test_watchdog_times_the_sample_stream_on_the_steady_clock():
    w = Watchdog(command_samples=10, sample_timeout_ns=20 * MS, check_period_ns=5 * MS)
    assert w.clock_check(10 ** 12) is None              # no sample yet: nothing to time
    t0 = 10 ** 12 + 3 * MS                              # steady clock, unrelated to stamps
    w.sample(0, t0)
    for t in range(5, 25, 5):                           # checks every 5 ms
        assert w.clock_check(t0 + t * MS) is None       # up to exactly the bound: fine
    assert w.clock_check(t0 + 25 * MS) == 'no samples for 25 ms'
    assert w.expired(t0 + 27 * MS + 999_999) == 'no samples for 27 ms'   # the same, unchanged
    w.sample(1, t0 + 28 * MS)                           # fresh again
    assert w.clock_check(t0 + 30 * MS) is None and w.expired(t0 + 30 * MS) is None
    w.sample(2, t0 + 31 * MS)
    assert w.expired(t0 + 60 * MS) == 'no samples for 29 ms'     # the stream comes first
    # a check 11 ms after the previous one: the driver was held up, no verdict; the next one
    assert w.clock_check(t0 + 41 * MS) is None and w.stale_samples(t0 + 41 * MS) is None
    assert w.clock_check(t0 + 52 * MS) is None          # late again (11 ms): still none
    assert w.clock_check(t0 + 56 * MS) == 'no samples for 25 ms'


def pairing(limit=4, history=64, timeout_ns=None):
    watchdog = Watchdog(limit, timeout_ns, None if timeout_ns is None else timeout_ns // 4)
    return CommandPairing(0.0, 10.0, 0.0, watchdog, history=history)


def test_commands_are_paired_by_stamp_clamped_and_held_when_one_side_is_late():
    p = pairing()
    assert p.sample(1 * T, 0) == NOTHING                                # k = 0
    assert p.command(A, 1 * T, 12.5, 500_000) == Outcome(faults=('clamped_command',))
    assert p.command(B, 1 * T, -3.0, 800_000) == Outcome(
        (Write(1 * T, (10.0, 0.0)),), ('clamped_command',), latency_s=pytest.approx(0.0008))
    assert p.command(B, 1 * T, 4.0, 900_000) == NOTHING                 # B's repeat
    assert p.command(A, 99 * T, 1.0, 1 * MS) == Outcome(faults=('unmatched_command',))
    assert p.sample(2 * T, 2 * MS) == NOTHING                           # k = 1
    assert p.command(A, 2 * T, math.nan, 2_100_000) == Outcome(faults=('nonfinite_command',))
    assert p.command(B, 2 * T, 6.0, 2_500_000) == NOTHING               # waits for A
    # the next sample: B answered sample 1, A did not: B's volts with A's held
    assert p.sample(3 * T, 4 * MS) == Outcome((Write(2 * T, (10.0, 6.0)),), ('late_command',))
    # A's late answer to sample 1 completes it (latency counted), written with the next
    assert p.command(A, 2 * T, 4.0, 4_500_000) == Outcome(latency_s=pytest.approx(0.0025))
    assert p.command(A, 3 * T, 5.0, 5 * MS) == NOTHING
    out = p.command(B, 3 * T, 5.5, 5_100_000)
    assert out.writes == (Write(3 * T, (5.0, 5.5)),) and out.latency_s == pytest.approx(0.0011)
    assert p.repeat(3 * T) == Write(3 * T, (5.0, 5.5))                  # a retransmission
    assert p.repeat(2 * T) is None and not p.vented and p.vent_reason is None


def test_watchdog_vents_every_sample_until_both_sides_answer_the_newest():
    p = pairing(limit=2)
    p.sample(0 * T, 0)
    p.command(A, 0, 6.0, 0)
    assert p.command(B, 0, 4.0, 0).writes == (Write(0, (6.0, 4.0)),)
    assert p.sample(1 * T, 2 * MS) == NOTHING                           # age 1
    assert p.sample(2 * T, 4 * MS) == NOTHING                           # age 2 = limit
    vent3 = Write(3 * T, VENT, vent=True)
    assert p.sample(3 * T, 6 * MS) == Outcome((vent3,), ('watchdog_vent',),
                                              tripped='no command from pam_a for 3 samples')
    assert p.vented and p.vent_reason == 'no command from pam_a for 3 samples'
    assert p.sample(4 * T, 8 * MS) == Outcome((Write(4 * T, VENT, vent=True),))
    assert p.repeat(4 * T) == Write(4 * T, VENT, vent=True)
    assert p.check(10 ** 12) == NOTHING                 # no sample timeout (lockstep)
    # answers to an older sample do not resume; no one-sided write while vented either
    p.command(A, 3 * T, 5.0, 8_500_000)
    assert p.command(B, 3 * T, 5.0, 8_600_000) == Outcome(latency_s=pytest.approx(0.0026))
    assert p.sample(5 * T, 10 * MS) == NOTHING                          # age 2: quiet, vented
    assert p.vented
    p.command(A, 5 * T, 5.5, 10_100_000)
    out = p.command(B, 5 * T, 5.2, 10_200_000)
    assert out.writes == (Write(5 * T, (5.5, 5.2)),) and out.resumed and not p.vented
    assert p.vent_reason is None
    assert p.shut_down() == Write(5 * T, VENT, vent=True) and p.vented
    assert p.vent_reason == SHUT_DOWN
    # a late answer to the newest sample must not un-vent a driver that is shutting down
    p.command(A, 5 * T, 6.0, 10_300_000)
    assert p.command(B, 5 * T, 6.0, 10_400_000) == NOTHING
    assert p.vented and p.vent_reason == SHUT_DOWN


def test_the_clock_check_vents_a_silent_sample_stream_and_fresh_answers_resume():
    p = pairing(limit=10, timeout_ns=20 * MS)
    assert p.check(10 ** 12) == NOTHING                 # before the first sample: no vent
    p.sample(7 * T, 0)
    p.command(A, 7 * T, 6.0, 100_000)
    assert p.command(B, 7 * T, 4.0, 200_000).writes == (Write(7 * T, (6.0, 4.0)),)
    for t in (5, 10, 15, 20):                           # up to 20 ms of silence: the bound
        assert p.check(t * MS) == NOTHING
    vent = Write(7 * T, VENT, vent=True)                # answers the newest sample
    assert p.check(25 * MS) == Outcome((vent,), ('watchdog_vent',),
                                       tripped='no samples for 25 ms')
    assert p.check(30 * MS) == Outcome((vent,))         # again at every check while silent
    assert p.vent_reason == 'no samples for 25 ms'
    # the plant is back: its first sample is vented until both sides answer it
    assert p.sample(22 * T, 40 * MS) == NOTHING and p.vented
    assert p.check(41 * MS) == NOTHING and p.vented     # fresh samples: the check is quiet
    p.command(A, 22 * T, 5.0, 40_300_000)
    out = p.command(B, 22 * T, 5.5, 40_400_000)
    assert out.writes == (Write(22 * T, (5.0, 5.5)),) and out.resumed
    assert not p.vented and p.vent_reason is None


def test_commands_match_only_recent_samples_and_shutdown_before_any_sample():
    p = pairing(history=2)
    assert p.shut_down() == Write(0, VENT, vent=True)
    p = pairing(history=2)
    for k in range(3):
        p.sample(k * T, 0)
    assert p.command(A, 0, 5.0, 0) == Outcome(faults=('unmatched_command',))
    assert p.command(A, 1 * T, 5.0, 0) == NOTHING


def _volts(angle_deg, p_a_kpa, p_b_kpa):
    return (float(scaling.angle_deg_to_volts(angle_deg)),
            float(scaling.pressure_kpa_to_volts(p_a_kpa)),
            float(scaling.pressure_kpa_to_volts(p_b_kpa)))


def test_sample_check_converts_or_names_the_fault():
    cfg = DriverConfig.from_values(defaults(SPECS))
    angle, p_a, p_b = check_sample((0.6, 1.4, 3.0), cfg)   # 0.05 V/deg, 1 V + 4 V/MPa
    assert (angle, p_a, p_b) == pytest.approx((12.0, 100.0, 500.0))
    assert check_sample(_volts(-120.0, 0.0, 0.0), cfg) == pytest.approx((-120.0, 0.0, 0.0))
    assert check_sample((0.6, 0.5, 5.5), cfg) == pytest.approx((12.0, -125.0, 1125.0))
    assert check_sample((math.inf, 1.4, 1.4), cfg) == 'nonfinite_sample'
    assert check_sample((0.0, 1.4, -AI_RAIL_V), cfg) == 'saturated_sample'
    assert check_sample((0.0, 0.49, 1.4), cfg) == 'pressure_out_of_range'
    assert check_sample((0.0, 1.4, 5.51), cfg) == 'pressure_out_of_range'
    assert check_sample((6.01, 1.4, 1.4), cfg) == 'angle_out_of_range'      # 120.2 deg
    assert AI_RAIL_V == pytest.approx(10.0 - 2 * 20.0 / 65536)


def test_driver_config_from_the_defaults_and_its_refusals():
    cfg = DriverConfig.from_values(defaults(SPECS))
    assert cfg.sample_period_ns == 2_000_000 and cfg.sample_period_s == pytest.approx(0.002)
    assert (cfg.watchdog_samples, cfg.vent_v, cfg.p_atm_pa) == (10, 0.0, 101325.0)
    assert (cfg.watchdog_timeout_ns, cfg.watchdog_check_period_ns) == (20 * MS, 5 * MS)
    for change, why in (({'watchdog_timeout_ms': 3.9}, 'two sample periods'),
                        ({'valve_min_v': 10.0}, 'valve_min_v'),
                        ({'vent_v': 10.0, 'valve_max_v': 9.0}, 'vent_v'),
                        ({'pressure_sensor_min_v': 6.0}, 'pressure_sensor_min_v'),
                        ({'angle_min_deg': 120.0}, 'angle_min_deg')):
        with pytest.raises(ValueError, match=why):
            DriverConfig.from_values({**defaults(SPECS), **change})
