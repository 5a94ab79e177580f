"""The whole node graph in lockstep on the simulated plant, in one process (isolated context).

- it tracks a sinusoid, and PID+AF beats PID on it (paper Sec. IV ordering);
- the same seed gives the same trajectory, another seed another one;
- a parameter set through the SetParameters service mid-run takes effect at the next sample,
  an invalid one is refused and changes nothing;
- NaN and out-of-range analog inputs never reach a valve command.
"""
import math

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from dualpam_bringup.graph.in_process import run_in_process
from dualpam_bringup.sim_bringup import GraphOptions
from dualpam_control.evaluation.scoring import score_record, scoring_window
from dualpam_sim.physics.plant import Plant

PERIOD_S = 2.0
REF = (('period_s', PERIOD_S), ('cycles', 2))


def options(method='pid_af', duration_s=2 * PERIOD_S, seed=0, extra=()):
    return GraphOptions(lockstep=True, duration_s=duration_s, method=method, seed=seed,
                        overrides=REF + tuple(extra))


@pytest.fixture(scope='module')
def runs():
    return {m: run_in_process(options(m), timeout_s=120) for m in ('pid', 'pid_af')}


@pytest.mark.slow
def test_graph_tracks_a_sinusoid_and_pid_af_beats_pid(runs):
    scores = {}
    for method, (traj, info) in runs.items():
        assert len(traj.t_s) == int(2 * PERIOD_S / 0.002)
        assert all(not f for f in info['faults'].values()), info['faults']
        second = scoring_window(traj.reference, window_s=(PERIOD_S, 2 * PERIOD_S))
        scores[method] = score_record(traj, second).metrics
        assert np.all(np.isfinite(traj.valve_v))
        assert np.all((traj.ao_v >= 0.0) & (traj.ao_v <= 10.0))
        # it tracks: the angle follows the 10..50 deg reference, well inside it
        late = traj.t_s >= PERIOD_S
        assert np.max(traj.theta_deg[late]) > 35 and np.min(traj.theta_deg[late]) < 25
        assert scores[method].mae_deg < 12.0
    assert scores['pid_af'].mae_deg < scores['pid'].mae_deg
    assert scores['pid_af'].rmse_deg < scores['pid'].rmse_deg
    assert np.all(runs['pid'][0].kp_amplification == 1.0)
    assert np.max(runs['pid_af'][0].kp_amplification) > 1.2


@pytest.mark.slow
def test_same_seed_same_trajectory_other_seed_other():
    a, _ = run_in_process(options(duration_s=0.4, seed=3))
    b, _ = run_in_process(options(duration_s=0.4, seed=3))
    c, _ = run_in_process(options(duration_s=0.4, seed=4))
    np.testing.assert_array_equal(a.theta_deg, b.theta_deg)
    np.testing.assert_array_equal(a.ao_v, b.ao_v)
    assert not np.array_equal(a.theta_deg, c.theta_deg)


def test_parameter_change_applies_at_the_next_sample_and_invalid_changes_nothing():
    state = {'client': None, 'future': None, 'bad': None, 'at': [], 'configs': []}

    def client_node(ctx):
        return rclpy.create_node('tuning_client', context=ctx)

    def progress(nodes, extra):
        loop = nodes[3]                                    # /pam_a/position_loop
        if state['client'] is None:
            state['client'] = AsyncParameterClient(extra[0], '/pam_a/position_loop')
            loop.add_post_set_parameters_callback(
                lambda params: state['at'].append(loop.last_answered_ns))
        amp = loop.compensator.kp_kpa_per_deg / 0.08
        if state['future'] is None and loop.last_answered_ns > 1_000_000_000 and amp > 1.05:
            # an integer for a float would do too; here: switch the method, bumplessly
            state['future'] = state['client'].set_parameters([Parameter('method', value='pid')])
        elif state['future'] is not None and state['future'].done() and state['bad'] is None:
            state['configs'].append(loop.compensator.config)
            state['bad'] = state['client'].set_parameters(
                [Parameter('kp0_kpa_per_deg', value=math.nan)])
        elif state['bad'] is not None and state['bad'].done() and len(state['configs']) == 1:
            state['configs'].append(loop.compensator.config)

    traj, _ = run_in_process(options(duration_s=1.6), extra_nodes=[client_node],
                             on_progress=progress)
    assert state['future'].result().results[0].successful
    bad = state['bad'].result().results[0]
    assert not bad.successful and bad.reason
    assert state['configs'][0] is state['configs'][1]      # refused: nothing changed
    (changed_at,) = state['at']                             # one accepted change
    i = int(np.searchsorted(traj.stamp_ns, changed_at))
    assert traj.stamp_ns[i] == changed_at
    assert traj.kp_amplification[i] > 1.05                  # the last sample before: PID+AF
    assert np.all(traj.kp_amplification[i + 1:] == 1.0)     # from the next sample on: PID
    # bumpless: the pressure reference keeps moving by one sample's increment, no jump
    steps = np.abs(np.diff(traj.p_ref_kpa[:, 0]))
    assert steps[i] < 3 * np.median(steps[i - 50:i]) + 1.0


class FaultyPlant(Plant):
    """A plant whose analog inputs go bad at given samples (NaN, rail, sensor out of range)."""

    BAD = {100: (math.nan, 1.4, 1.2), 101: (0.5, math.nan, 1.2), 150: (10.0, 1.4, 1.2),
           200: (0.5, 0.05, 1.2), 250: (0.5, 1.4, 9.0)}

    def __init__(self):
        super().__init__(n=1, seed=[0, 0])
        self.k = 0

    def reset(self, seed=None):
        self.k = 0
        return super().reset(seed)

    def step_one(self, ao_a, ao_b):             # the plant node's path
        ai = super().step_one(ao_a, ao_b)
        self.k += 1
        return list(self.BAD.get(self.k, ai))


@pytest.mark.slow
def test_nan_and_out_of_range_samples_never_reach_a_valve_command():
    traj, info = run_in_process(options(duration_s=0.6, extra=(('lockstep_timeout_s', 0.25),)),
                                plant=FaultyPlant())
    bad_stamps = {k * 2_000_000 for k in FaultyPlant.BAD}
    assert not bad_stamps & set(traj.stamp_ns.tolist())     # never published as a sample
    faults = info['faults']['/daq_driver']
    assert faults['nonfinite_sample'] == 2 and faults['saturated_sample'] == 1
    assert faults['pressure_out_of_range'] == 2
    assert 'watchdog_vent' not in faults                     # single bad samples: no vent
    assert np.all(np.isfinite(traj.valve_v)) and np.all(np.isfinite(traj.ao_v))
    assert len(traj.t_s) == 300 - len(FaultyPlant.BAD)
    assert info['faults']['/plant']['lockstep_timeout'] == len(FaultyPlant.BAD)
