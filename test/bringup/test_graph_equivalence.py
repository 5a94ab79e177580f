"""The node graph in lockstep computes what the core closed loop computes; wiring adds only delay.

Three comparisons on the same plant seed (one 2 s sinusoid, PID+AF, 1 s of samples):

- with ``reference_delay_samples: 0`` the graph equals `dualpam_sim.experiments.closed_loop` to 1e-9
  (deg, kPa, V): the volts<->SI conversions on the wire (deg<->rad, kPa<->Pa) round-trip;
- with the default delay of one sample the graph equals, to 1e-9, a loop written here from
  the core classes in which each pressure loop uses the P_d of the previous sample;
- that one-sample transport delay moves the angle by at most 1 deg from the closed loop over
  this second (stated tolerance; measured 0.63 deg on the twin, at 0.14 s, in the start-up
  transient from 0 to 30 deg, where the valve, line and bending-mode lag of doc/plant.md
  amplify it), and the tracking MAE by less than 0.2 deg (measured 0.07 deg).
"""
from dataclasses import replace

import numpy as np
import pytest

from dualpam_bringup.graph.in_process import run_in_process
from dualpam_bringup.sim_bringup import GraphOptions, default_params_file
from dualpam_control.core.compensator import Compensator, CompensatorConfig, Method
from dualpam_control.core.outer_loop import PressureLimits
from dualpam_control.core.pressure_loop import PressureLoop
from dualpam_control.core.references import Sinusoid
from dualpam_drivers import rig
from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_sim.experiments.closed_loop import simulate
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import write_plant_params
from dualpam_sim.physics.plant import Plant
from dualpam_sim.tuning.outputs import write_params_yaml
from dualpam_sim.tuning.space import config_of, settings_of

DURATION_S = 1.0
T = 0.002
REF = Sinusoid(30.0, 20.0, 2.0, 3)
REF_OVERRIDES = (('period_s', 2.0), ('cycles', 3))


def graph(delay):
    opts = GraphOptions(lockstep=True, duration_s=DURATION_S, method='pid_af', seed=0,
                        overrides=REF_OVERRIDES + (('reference_delay_samples', delay),))
    record, info = run_in_process(opts, timeout_s=120)
    assert all(not f for f in info['faults'].values()), info['faults']
    return record


def delayed_loop(n, delay):
    """The cascade on the core classes, pressure loops fed P_d(k - delay); P_d(-1) = start."""
    plant = Plant(n=1, seed=[0, 0])
    ai = plant.reset()
    comp = Compensator(CompensatorConfig(method=Method.PID_AF),
                       PressureLimits(rig.P_MIN_KPA, rig.P_MAX_KPA),
                       (0.0, 0.0), T)
    inner = PressureLoop(shape=(2,))
    used = np.zeros(2)
    out = {k: [] for k in ('theta', 'p_ref', 'u')}
    for k in range(n):
        theta = scaling.volts_to_angle_deg(ai[0, 0])
        p = scaling.volts_to_pressure_kpa(ai[0, 1:])
        step = comp.update(k * T, REF.value(k * T), theta)
        if delay == 0:
            used = step.p_ref_kpa
        u = scaling.quantize_ao(inner.update(used, p, T))
        used = step.p_ref_kpa
        out['theta'].append(theta)
        out['p_ref'].append(step.p_ref_kpa)
        out['u'].append(u)
        ai = plant.step(u[None, :])
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope='module')
def closed_loop():
    (record,) = simulate(REF, 'pid_af', repeats=1, seed=0, duration_s=DURATION_S)
    return record


@pytest.fixture(scope='module')
def graph_delayed():
    return graph(1)


def test_graph_without_delay_equals_the_core_closed_loop(closed_loop):
    g = graph(0)
    n = len(g.t_s)
    assert n == int(round(DURATION_S / T))
    np.testing.assert_array_equal(g.stamp_ns, np.arange(n) * 2_000_000)
    cl = closed_loop
    tol = dict(rtol=0, atol=1e-9)
    np.testing.assert_allclose(g.theta_d_deg, cl.theta_d_deg[:n], **tol)
    np.testing.assert_allclose(g.theta_deg, cl.theta_deg[:n], **tol)
    np.testing.assert_allclose(g.p_kpa, cl.p_kpa[:n], **tol)
    np.testing.assert_allclose(g.p_ref_kpa, cl.p_ref_kpa[:n], **tol)
    np.testing.assert_allclose(scaling.quantize_ao(g.ao_v), cl.valve_v[:n], **tol)
    np.testing.assert_allclose(g.kp_kpa_per_deg, cl.kp_kpa_per_deg[:n], **tol)
    np.testing.assert_allclose(g.kp_amplification, cl.kp_amplification[:n], **tol)
    # both records say what ran: the same reference, method, K_P(0) and seed
    assert (g.method, g.kp0_kpa_per_deg, g.seed) == (cl.method, cl.kp0_kpa_per_deg, cl.seed)
    assert (g.reference.period_s, g.reference.periods) == (2.0, 3)
    assert g.reference.description == cl.reference.description


@pytest.mark.slow
def test_graph_default_delay_equals_core_loop_with_one_sample_delay(graph_delayed):
    g = graph_delayed
    ref = delayed_loop(len(g.t_s), delay=1)
    np.testing.assert_allclose(g.theta_deg, ref['theta'], rtol=0, atol=1e-9)
    np.testing.assert_allclose(g.p_ref_kpa, ref['p_ref'], rtol=0, atol=1e-9)
    np.testing.assert_allclose(scaling.quantize_ao(g.ao_v), ref['u'], rtol=0, atol=1e-9)
    # and the same loop without the delay is the closed loop of dualpam_sim
    zero = delayed_loop(50, delay=0)
    (cl,) = simulate(REF, 'pid_af', repeats=1, seed=0, duration_s=0.1)
    np.testing.assert_allclose(zero['theta'], cl.theta_deg[:50], rtol=0, atol=1e-9)


def test_one_sample_delay_changes_the_run_only_slightly(graph_delayed, closed_loop):
    g = graph_delayed
    n = len(g.t_s)
    assert np.max(np.abs(g.theta_deg - closed_loop.theta_deg[:n])) < 1.0
    mae_graph = np.mean(np.abs(g.theta_d_deg - g.theta_deg))
    mae_core = np.mean(np.abs(closed_loop.theta_d_deg[:n] - closed_loop.theta_deg[:n]))
    assert abs(mae_graph - mae_core) < 0.2
    assert not np.allclose(g.theta_deg, closed_loop.theta_deg[:n], atol=1e-9)  # delay is real


def test_the_graph_runs_the_plant_of_a_plant_params_file(tmp_path):
    """``plant_params_file`` (``dualpam sim --plant-params``) reaches the plant node: the graph
    equals the core closed loop on the same, changed plant, and differs from the default one."""
    base = PlantParams()
    stiffer = replace(base, plate_stiffness_nm_per_rad=1.3 * base.plate_stiffness_nm_per_rad)
    path = tmp_path / 'stiffer.yaml'
    write_plant_params(path, stiffer)
    opts = GraphOptions(lockstep=True, duration_s=0.2, method='pid_af', seed=0,
                        plant_params_file=str(path),
                        overrides=REF_OVERRIDES + (('reference_delay_samples', 0),))
    g, info = run_in_process(opts, timeout_s=120)
    assert all(not f for f in info['faults'].values()), info['faults']
    n = len(g.t_s)
    (cl,) = simulate(REF, 'pid_af', repeats=1, seed=0, duration_s=0.2, plant_params=stiffer)
    np.testing.assert_allclose(g.theta_deg, cl.theta_deg[:n], rtol=0, atol=1e-9)
    (default,) = simulate(REF, 'pid_af', repeats=1, seed=0, duration_s=0.2)
    assert np.max(np.abs(g.theta_deg - default.theta_deg[:n])) > 0.1


def test_the_graph_runs_the_law_of_a_tuned_params_file(tmp_path):
    """A ``dualpam tune`` YAML loaded with the params files (as ``dualpam main --params-file``
    does) gives the graph the core closed loop's run under the same tuned law (1e-9)."""
    names = ('m1_kpa_per_deg_s', 'b1_deg_per_s', 'mu', 'kp_max_ratio', 'leak_tau_s')
    values = (0.09, 17.4, 0.25, 2.0, 0.2)
    path = tmp_path / 'tuned.yaml'
    write_params_yaml(path, names, values, 'test')
    opts = GraphOptions(params_files=(default_params_file(), str(path)), lockstep=True,
                        duration_s=DURATION_S, method='pid_af', seed=0,
                        overrides=REF_OVERRIDES + (('reference_delay_samples', 0),))
    g, info = run_in_process(opts, timeout_s=120)
    assert all(not f for f in info['faults'].values()), info['faults']
    n = len(g.t_s)
    settings = settings_of(config_of(names, values))
    (cl,) = simulate(REF, 'pid_af', repeats=1, seed=0, duration_s=DURATION_S, settings=settings)
    np.testing.assert_allclose(g.theta_deg, cl.theta_deg[:n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(g.kp_kpa_per_deg, cl.kp_kpa_per_deg[:n], rtol=0, atol=1e-9)
    (paper,) = simulate(REF, 'pid_af', repeats=1, seed=0, duration_s=DURATION_S)
    assert np.max(np.abs(g.kp_kpa_per_deg - paper.kp_kpa_per_deg[:n])) > 1e-3   # it changed
