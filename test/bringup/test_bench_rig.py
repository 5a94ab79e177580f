"""``dualpam bench rig``: its arithmetic on hand-made figures, and the fake library's record of
latch -> AO write times that it reads (the benchmark itself is not run: it takes a minute and
measures the machine, not the code)."""
import argparse
import math
import time

import pytest

from dualpam_bringup.bench import rig as bench_rig
from dualpam_drivers.daq.contec.caio import Caio, float_array
from dualpam_drivers.errors import CommandError
from dualpam_sim.rig_emulator.fake_board import ANSWER_BIN_NS, ANSWER_BINS, AnswerStats


def test_answer_stats_from_a_hand_made_histogram():
    hist = [0] * ANSWER_BINS
    hist[3], hist[10], hist[39], hist[40] = 5, 3, 1, 1     # 150-200 us ... 2.00-2.05 ms
    stats = AnswerStats(latches=12, answered=10, hist=tuple(hist))
    assert stats.share_within(2_000_000) == pytest.approx(9 / 12)    # bins 0-39: < 2 ms
    assert stats.percentile_ms(50) == pytest.approx(0.2)   # the 5th of 10: bin 3's upper edge
    assert stats.percentile_ms(99) == pytest.approx(2.05)
    later = AnswerStats(20, 17, tuple(h + (7 if k == 3 else 0) for k, h in enumerate(hist)))
    assert later - stats == AnswerStats(8, 7, tuple(7 if k == 3 else 0 for k in range(100)))
    assert math.isnan(AnswerStats(0, 0, (0,) * ANSWER_BINS).share_within(2_000_000))


def test_the_fake_library_times_the_first_ao_write_after_each_latch(board):
    caio = Caio(str(board.library))
    ai, ao = caio.init('AIO000'), caio.init('AIO001')
    data, out = float_array(16), float_array(8)
    t0 = time.monotonic_ns()
    caio.multi_ai(ai, data)                  # a software-timed latch
    caio.multi_ao(ao, out)                   # answers it ...
    t1 = time.monotonic_ns()
    caio.multi_ao(ao, out)                   # ... this one answers nothing new
    caio.multi_ai(ai, data)                  # a latch no write answers
    stats = board.answers('AIO000')
    assert (stats.latches, stats.answered, sum(stats.hist)) == (2, 1, 1)
    (bin_,) = [k for k, n in enumerate(stats.hist) if n]
    assert bin_ <= (t1 - t0) // ANSWER_BIN_NS
    caio.exit(ai)
    caio.exit(ao)


def test_the_results_table():
    result = {'duration_s': 60.0, 'rt_priority': 40, 'fifo': True, 'vent_s': 0.0044,
              'board': {'latches': 30000, 'on_time_share': 0.99916, 'latency_p50_ms': 0.81,
                        'latency_p99_ms': 1.5, 'unseen': 3},
              'driver': {'on_time_share': 0.9995, 'latency_p50_ms': 0.6, 'latency_p99_ms': 0.9,
                         'rig.arming': 'tripped', 'rig.trips.watchdog': 1.0,
                         'rig.trips.overrun': 0.0}}
    text = bench_rig.results_markdown(result, 'dualpam bench rig', 1.0)
    rows = {line.split(' | ')[0].lstrip('| '): line.split(' | ')[1:]
            for line in text.splitlines() if line.startswith('| ')}
    assert rows['valve command on the AO board before the next sample (board)'] == \
        ['99.92 %', '>= 99.9 % |']
    assert rows['latch -> AO write latency p50 / p99 (board, 50 us bins)'][0] == '0.81 ms / 1.50 ms'
    assert rows['guardian: SIGKILL of the driver -> safe volts on the AO board'][0] == '4.40 ms'
    assert (rows['arming state at the end; trips since the start (armed or not)'][0]
            == 'tripped; watchdog 1')
    assert '60 s at 500 Hz; driver + pressure loops: SCHED_FIFO 40.' in text


def test_a_page_without_the_block_is_refused_before_anything_runs(tmp_path):
    page = tmp_path / 'page.md'
    page.write_text('# no block\n', encoding='utf-8')
    args = argparse.Namespace(duration=60.0, warmup=3.0, rt_priority=0, doc=page)
    with pytest.raises(CommandError, match="no generated block 'bench-rig'"):
        bench_rig.run(args)
