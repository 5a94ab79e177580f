"""Pieces of ``dualpam bench graph`` that need no running graph: the real-time factor from the
plant's diagnostics, the lockstep floor's arithmetic, and CPU pinning (``--pin``)."""
import pytest

from dualpam_bringup.bench import graph as bench_graph
from dualpam_bringup.graph.cpu_pinning import allowed_cpus, pin_cpus, pin_prefix
from dualpam_bringup.sim_bringup import GraphOptions, node_command
from dualpam_drivers.errors import CommandError


class _Probe:
    """`DiagnosticsProbe`'s history of a graph in namespace /arm2."""

    def __init__(self, samples):
        self.history = {'/arm2/plant': [(t, {'samples': n}) for t, n in samples]}

    def name(self, node):
        return '/arm2' + node


def test_real_time_factor_ignores_a_late_status_of_the_previous_run():
    # a stale status (5000 samples, from the run before) arrives first: it used to make the
    # factor negative; the run's own statuses give 500 samples of 2 ms in 1 s
    probe = _Probe([(0.0, 5000), (1.0, 250), (2.0, 750)])
    assert bench_graph._rtf(probe, 2e-3) == pytest.approx(1.0)
    assert bench_graph._rtf(_Probe([(0.0, 100), (0.5, 600)]), 2e-3) == pytest.approx(2.0)
    one = bench_graph._rtf(_Probe([(0.0, 100)]), 2e-3)
    assert one != one                                    # NaN with one status
    assert bench_graph.rtf_text(one).startswith('n/a (fewer than two plant statuses')
    assert bench_graph.rtf_text(3.414) == '3.41x'


def test_lockstep_floor_is_the_longer_of_the_path_and_the_cpu():
    wiring = {'plant': (1, 1), 'driver': (3, 4), 'loop': (2, 1)}     # 12 messages
    # one process: 12 x 100 us of CPU on one thread (1.2 ms) beats 4 x 200 us / 2 of path
    assert bench_graph.lockstep_rtf_floor(200e-6, 100e-6, wiring, 2e-3, True, 2) == (
        pytest.approx(2e-3 / 1.2e-3))
    # separate processes on 2 cores: 0.6 ms of CPU per core; path 4 x 400 us / 2 = 0.8 ms
    assert bench_graph.lockstep_rtf_floor(400e-6, 100e-6, wiring, 2e-3, False, 2) == (
        pytest.approx(2e-3 / 0.8e-3))


def test_pin_parses_cpu_lists_and_refuses_cpus_not_available():
    cpus = allowed_cpus()
    assert pin_cpus('') == ()
    assert pin_cpus('auto') == (cpus[-1],)
    assert pin_cpus(f'{cpus[0]}-{cpus[-1]}') == cpus
    for bad in ('x', '3-1', '-1', '1,,2'):
        with pytest.raises(CommandError, match='--pin takes CPUs'):
            pin_cpus(bad)
    with pytest.raises(CommandError, match='not available here'):
        pin_cpus(str(max(cpus) + 1))


def test_critical_processes_run_on_the_pinned_cpus_the_others_elsewhere():
    cpus = allowed_cpus()
    pin = (cpus[-1],)
    rest = ','.join(str(c) for c in cpus if c != cpus[-1])
    options = GraphOptions(pin_cpus=pin)
    for exe in ('plant', 'daq_driver', 'pressure_loop'):
        assert node_command(exe, '/', options)[:3] == ['taskset', '-c', str(cpus[-1])]
    assert pin_prefix('reference', pin) == (['taskset', '-c', rest] if rest else [])
    assert 'taskset' not in node_command('plant', '/', GraphOptions())
