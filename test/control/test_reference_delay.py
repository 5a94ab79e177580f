"""The pressure loop's reference-delay policy, walked sample by sample without rclpy.

Which P_d answers pressure sample k (delay d: the P_d of sample k - d), what happens when it
is late (real time: the newest older one, then no answer after the timeout; lockstep: wait),
and the lockstep hold of the first answer until the first P_d.
"""
from dualpam_control.core.reference_delay import Choice, ReferenceDelay, Release

T = 2_000_000                            # one sample, ns
P_START = 5.0                            # kPa gauge


def test_real_time_delay_one_late_stale_and_recovered():
    r = ReferenceDelay(delay=1, p_start_kpa=P_START, timeout_samples=2, lockstep=False)
    assert r.sample(0, 's0') == Choice(P_START)         # k = 0: no P_d(-1): the start value
    assert not r.hold('answer 0')                        # real time never holds
    assert r.reference(0, 10.0) == Release()
    assert r.sample(1 * T, 's1') == Choice(10.0)         # P_d(0), on time
    assert r.sample(2 * T, 's2') == Choice(10.0, 'late_reference')   # P_d(1) late: 2 since
    assert r.sample(3 * T, 's3') == Choice(None, 'stale_reference')  # 3 > timeout: silent
    assert r.reference(2 * T, 12.0) == Release()
    assert r.sample(4 * T, 's4') == Choice(12.0, 'late_reference')   # P_d(3) missing
    assert r.reference(2 * T, 99.0) == Release()         # a repeated P_d changes nothing ...
    assert r.sample(5 * T, 's5') == Choice(12.0, 'late_reference')   # ... nor resets the count
    assert r.sample(6 * T, 's6') == Choice(None, 'stale_reference')
    assert r.reference(6 * T, 13.0) == Release()
    assert r.sample(7 * T, 's7') == Choice(13.0)


def test_real_time_without_any_reference_never_answers_after_the_first_sample():
    r = ReferenceDelay(delay=1, p_start_kpa=P_START, timeout_samples=5, lockstep=False)
    assert r.sample(0, 's0') == Choice(P_START)
    assert r.sample(1 * T, 's1') == Choice(None, 'no_reference')


def test_delay_zero_uses_the_p_d_of_the_same_sample():
    r = ReferenceDelay(delay=0, p_start_kpa=P_START, timeout_samples=5, lockstep=False)
    r.reference(0, 7.0)
    assert r.sample(0, 's0') == Choice(7.0)
    r = ReferenceDelay(delay=0, p_start_kpa=P_START, timeout_samples=5, lockstep=True)
    assert r.sample(0, 's0') == Choice(None)            # lockstep: wait for P_d(0)
    assert r.reference(0, 7.0) == Release(pending=('s0', 7.0))


def test_lockstep_holds_the_first_answer_and_waits_for_the_exact_p_d():
    r = ReferenceDelay(delay=1, p_start_kpa=P_START, timeout_samples=2, lockstep=True)
    assert r.sample(0, 's0') == Choice(P_START)
    assert r.hold('answer 0')                            # no P_d seen yet: held
    assert r.sample(1 * T, 's1') == Choice(None)         # waits for P_d(0), no fault
    assert r.reference(0, 20.0) == Release(held='answer 0', pending=('s1', 20.0))
    assert not r.hold('answer 1')
    assert r.sample(2 * T, 's2') == Choice(None)         # waits for P_d(1) ...
    assert r.sample(3 * T, 's3') == Choice(None)         # ... replaced: now waits for P_d(2)
    assert r.reference(1 * T, 21.0) == Release()
    assert r.reference(2 * T, 22.0) == Release(pending=('s3', 22.0))
    for k in range(4, 9):                                # no timeout in lockstep
        assert r.sample(k * T, f's{k}') == Choice(None)


def test_only_the_newest_p_d_are_kept():
    r = ReferenceDelay(delay=1, p_start_kpa=P_START, timeout_samples=5, lockstep=False,
                       history=2)
    for k, p in enumerate((1.0, 2.0, 3.0)):
        r.reference(k * T, p)
    r.sample(0, 's0')                                    # P_d(0) was dropped: late
    assert r.sample(1 * T, 's1') == Choice(3.0, 'late_reference')
    assert r.sample(2 * T, 's2') == Choice(2.0)          # P_d(1) is still there
