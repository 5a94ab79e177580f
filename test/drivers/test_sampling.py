"""The per-sample bookkeeping of the nodes, walked step by step without rclpy.

`StampGate` (new / repeat / out of order / pending, with the cached answers), `StampPair`
(two inputs of one sample), `LatencyHistogram` and `AnswerLatency`.
"""
import math

import pytest

from dualpam_drivers.sampling.latency import AnswerLatency, LatencyHistogram
from dualpam_drivers.sampling.stamp_gate import Arrival, StampGate
from dualpam_drivers.sampling.stamp_pair import StampPair

T = 2_000_000                            # one sample, ns


def test_gate_walk_with_one_answer():
    g = StampGate()
    assert g.newest == -1 and g.answers == ()
    assert g.arrive(0) is Arrival.NEW
    g.accept(0)
    assert g.arrive(0) is Arrival.PENDING              # accepted, not answered yet
    g.remember(0, 'a0')
    assert g.arrive(0) is Arrival.REPEAT and g.answers == ('a0',)
    assert g.arrive(T) is Arrival.NEW
    g.accept(T)                                        # sample 1 waits for its answer ...
    assert g.arrive(T) is Arrival.PENDING
    assert g.arrive(0) is Arrival.REPEAT               # ... sample 0 still has one to repeat
    g.remember(T, 'a1')
    assert g.answers == ('a1',)
    assert g.arrive(0) is Arrival.OUT_OF_ORDER         # older than the newest answer
    assert g.arrive(T) is Arrival.REPEAT
    assert g.arrive(3 * T) is Arrival.NEW              # a gap is fine
    with pytest.raises(ValueError):
        g.accept(T)                                    # not newer than the newest
    assert g.newest == T


def test_gate_repeats_the_last_two_answers_with_depth_two():
    g = StampGate(depth=2)
    for k in range(3):
        g.accept(k * T)
        g.remember(k * T, f'a{k}')
    assert g.answers == ('a1', 'a2')
    assert g.arrive(2 * T) is Arrival.REPEAT
    assert g.arrive(1 * T) is Arrival.OUT_OF_ORDER     # only the newest sample repeats
    with pytest.raises(ValueError):
        StampGate(depth=0)


def test_pair_matches_two_inputs_of_the_same_sample_in_either_order():
    p = StampPair()
    assert all(math.isnan(v) for v in p.values)        # empty
    p.put(0, T, 1.5)
    assert not p.matched(T)
    p.put(1, T, 2.5)
    assert p.matched(T) and p.values == (1.5, 2.5)
    p.put(1, 2 * T, 3.0)                               # the angle of the next sample first
    assert not p.matched(2 * T) and not p.matched(T)
    p.put(0, 2 * T, 4.0)
    assert p.matched(2 * T) and p.values == (4.0, 3.0)
    p.put(0, T, 9.0)                                   # an old input spoils the pair
    assert not p.matched(2 * T)


def test_latency_histogram_percentiles_are_bin_upper_edges():
    h = LatencyHistogram()
    assert math.isnan(h.percentile(50))
    bin_s = LatencyHistogram.BIN_S
    for latency in (5e-6, 15e-6, 15e-6, 1.0, -1.0):    # bins 0, 1, 1, last, 0
        h.add(latency)
    assert h.n == 5 and h.counts[0] == 2 and h.counts[1] == 2 and h.counts[-1] == 1
    assert h.percentile(40) == pytest.approx(1 * bin_s)   # rank 2: bin 0
    assert h.percentile(50) == pytest.approx(2 * bin_s)   # rank 2.5: bin 1
    assert h.percentile(80) == pytest.approx(2 * bin_s)   # rank 4: bin 1
    assert h.percentile(100) == pytest.approx(len(h.counts) * bin_s) and \
        len(h.counts) * bin_s >= 0.1                       # the last bin reaches max_s


def test_answer_latency_skips_the_start_and_counts_every_later_sample():
    s = AnswerLatency(period_s=0.002, skip=1)
    s.sample()                           # sample 0
    s.answer(0.001)                      # answer 1: skipped
    s.sample()                           # sample 1: 1 answer, not > skip: not counted
    s.answer(0.003)                      # answer 2: late
    s.sample()                           # sample 2: counted 1
    s.answer(0.002)                      # answer 3: on time (<= one period)
    s.sample()                           # sample 3: counted 2
    s.sample()                           # sample 4: sample 3 unanswered, counted 3
    out = s.summary()
    assert (out['answered'], out['counted'], s.on_time) == (3, 3, 1)
    assert out['on_time_share'] == pytest.approx(1 / 3)
    bin_s = LatencyHistogram.BIN_S       # percentiles: the upper edge of the value's bin
    assert 0.002 < out['latency_p50_s'] <= 0.002 + bin_s + 1e-12
    assert 0.003 < out['latency_p99_s'] <= 0.003 + bin_s + 1e-12
    assert math.isnan(AnswerLatency(0.002).summary()['on_time_share'])


def test_the_share_is_never_above_one_when_read_between_an_answer_and_the_next_sample():
    s = AnswerLatency(period_s=0.002)
    for k in range(3):                   # every sample answered on time, read after its answer
        s.sample()
        s.answer(0.001)
        out = s.summary()
        assert (out['counted'], out['answered']) == (k, k + 1)   # the newest not yet counted
        assert out['on_time_share'] == 1.0
    s.sample()                           # a sample left unanswered counts once superseded
    s.sample()
    assert s.summary()['on_time_share'] == pytest.approx(3 / 4)
