"""Record the golden outputs of the per-sample laws from the code of this commit (issue 28).

Run once, before the laws were rewritten as one source:  python test/data/golden/record.py
It writes compensator.npz, pressure_loop.npz, plant.npz and protocol_metrics.csv here; the
inputs and the settings of every scenario are stored with the outputs (``meta``, JSON), so that
test/test_golden_laws.py can replay them on any later code.
"""
import dataclasses
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from dualpam_control.core.compensator import Compensator, CompensatorConfig
from dualpam_control.core.gain_bounds import GainBounds
from dualpam_control.core.outer_loop import OuterGains, PressureLimits
from dualpam_control.core.pressure_loop import PressureLoop, PressureLoopGains
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.plant import Plant

HERE = Path(__file__).resolve().parent
T = 0.002


def _stamps(n, seed, jitter=0.25):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.uniform((1 - jitter) * T, (1 + jitter) * T, n))


def _tracking(t, theta_d, lag_s=0.08, noise=0.05, seed=0):
    rng = np.random.default_rng(seed + 100)
    return np.interp(t - lag_s, t, theta_d) + noise * rng.standard_normal(len(t))


def compensator_scenarios():
    """name -> (config flat dict, limits, events {k: [kind, value]}, t, theta_d, theta)."""
    out = {}
    n = 3000
    t = _stamps(n, 1)
    td = 30 + 20 * np.sin(2 * np.pi * t / 2.0)
    td[2200:] = td[2200]                                  # a hold: the leak
    out['sinus_jitter_hold'] = ({}, {}, {}, t, td, _tracking(t, td))

    t = _stamps(n, 2)
    td = 30 + 20 * np.sin(2 * np.pi * t / 4.0)
    th = _tracking(t, td, seed=2)
    t[0] = np.nan                                          # no first sample yet
    t[100] = t[99]                                         # repeated stamp
    t[200] = t[199] - 0.001                                # out of order
    t[300] = np.inf
    t[400] = np.nan
    td[500] = np.nan
    th[600] = np.nan
    th[601] = np.inf
    td[700] = -np.inf
    t[800:803] = t[799]                                    # three repeats in a row
    out['bad_stamps'] = ({}, {}, {}, t, td, th)

    t = np.arange(n) * T
    td = 30 + 25 * np.sign(np.sin(2 * np.pi * t / 2.4))
    th = np.where(np.sin(2 * np.pi * t / 2.4) > 0, 0.0, 60.0)
    cfg = {'method': 'pid_ff', 'ki_kpa_per_deg_s': 2.0, 'kd_kpa_s_per_deg': 5e-4,
           'kp0_kpa_per_deg': 0.3}
    out['both_limits_ki_kd'] = (cfg, {'p_min_kpa': 20.0, 'p_max_kpa': 450.0}, {}, t, td, th)

    t = np.arange(n) * T
    td = np.where(t < 0.5, 10.0, 50.0)                     # a step: the guard
    saw = 30 + 15 * np.sin(2 * np.pi * t / 0.9) ** 3       # sharp turns: the ceiling
    td = np.where(t < 2.5, td, saw)
    cfg = {'kp_max_ratio': 1.5, 'guard_d1_deg_per_s': 60.0, 'guard_d2_deg_per_s2': 300.0}
    out['step_guard_ceiling'] = (cfg, {}, {}, t, td, _tracking(t, td, seed=3))

    t = _stamps(n, 4, jitter=0.05)
    td = 30 + 20 * np.sin(2 * np.pi * t / 2.0)
    events = {500: ['method', 'pid'], 1000: ['method', 'pid_ff'], 1500: ['method', 'pid_af'],
              2000: ['config', {'kp0_kpa_per_deg': 0.12}],
              2300: ['config', {'kp0_kpa_per_deg': 0.12, 'kp_max_ratio': 1.2,
                                'pseudo_diff_tau_s': 0.05}],
              2600: ['reset', None]}
    out['method_switch'] = ({}, {}, events, t, td, _tracking(t, td, seed=4))

    t = np.arange(n) * T
    td = 30 + 20 * np.sin(2 * np.pi * t / 2.0)
    td[1500:] = td[1500]
    out['paper_exact'] = ({'paper_exact': True}, {}, {}, t, td, _tracking(t, td, seed=5))
    return out


def record_compensator():
    arrays, meta = {}, {}
    for name, (flat, limits, events, t, td, th) in compensator_scenarios().items():
        base = CompensatorConfig.from_flat(flat)
        comp = Compensator(base, PressureLimits(**limits), shape=())
        rows = []
        for k in range(len(t)):
            if k in events:
                kind, value = events[k]
                if kind == 'method':
                    comp.set_method(value)
                elif kind == 'config':
                    comp.set_config(CompensatorConfig.from_flat(
                        {**flat, 'method': comp.config.method.value, **value}))
                else:
                    comp.reset()
            s = comp.update(t[k], td[k], th[k])
            rows.append([*s.p_ref_kpa, float(s.kp_kpa_per_deg), float(s.d1_deg_per_s),
                         float(s.d2_deg_per_s2), *s.dp_fb_kpa, *s.dp_ff_kpa, float(s.fault)])
        arrays[f'{name}.inputs'] = np.column_stack([t, td, th])
        arrays[f'{name}.outputs'] = np.array(rows)
        meta[name] = {'config': flat, 'limits': limits,
                      'events': {str(k): v for k, v in events.items()}}
    meta['columns'] = ['p_ref_a_kpa', 'p_ref_b_kpa', 'kp_kpa_per_deg', 'd1_deg_per_s',
                       'd2_deg_per_s2', 'dp_fb_a_kpa', 'dp_fb_b_kpa', 'dp_ff_a_kpa',
                       'dp_ff_b_kpa', 'fault']
    np.savez_compressed(HERE / 'compensator.npz', meta=np.array(json.dumps(meta)), **arrays)


def record_pressure_loop():
    arrays, meta = {}, {}
    n = 2000
    rng = np.random.default_rng(7)
    t = np.arange(n) * T
    p_ref = 200 + 150 * np.sin(2 * np.pi * t / 1.5)
    p_ref[600:800] = 700.0                                  # far above: the high limit
    p_ref[900:1100] = 0.0                                   # far below: the low limit
    p = 200 + 140 * np.sin(2 * np.pi * (t - 0.05) / 1.5) + rng.normal(0, 2, n)
    p[1100:1300] = 650.0
    dt = np.full(n, T) * rng.uniform(0.8, 1.2, n)
    dt[50], dt[51], dt[52], dt[53] = 0.0, -T, np.nan, np.inf
    p_ref[60], p[61], p[62] = np.nan, np.nan, -np.inf
    scenarios = {
        'paper': ({}, {}),
        'strong_pid': ({'p_v_per_kpa': 0.05, 'i_v_per_kpa_s': 0.4, 'd_v_s_per_kpa': 2e-4},
                       {700: ['gains', {'p_v_per_kpa': 0.02, 'i_v_per_kpa_s': 1.0,
                                        'd_v_s_per_kpa': 0.0}],
                        1500: ['reset', None]}),
    }
    for name, (gains, events) in scenarios.items():
        loop = PressureLoop(PressureLoopGains(**gains), shape=())
        rows = []
        for k in range(n):
            if k in events:
                kind, value = events[k]
                if kind == 'gains':
                    loop.gains = PressureLoopGains(**value)
                else:
                    loop.reset()
            v = loop.update(p_ref[k], p[k], dt[k])
            rows.append([float(v), float(loop.p_term_v), float(loop.i_term_v),
                         float(loop.d_term_v), float(loop.fault)])
        arrays[f'{name}.outputs'] = np.array(rows)
        meta[name] = {'gains': gains, 'events': {str(k): v for k, v in events.items()}}
    arrays['inputs'] = np.column_stack([p_ref, p, dt])
    meta['columns'] = ['volts', 'p_term_v', 'i_term_v', 'd_term_v', 'fault']
    np.savez_compressed(HERE / 'pressure_loop.npz', meta=np.array(json.dumps(meta)), **arrays)


def moved_params():
    """Every PlantParams field moved off its default (floats x1.07, tuples too, more
    sub-steps), still valid."""
    base = PlantParams()
    changes = {}
    for f in dataclasses.fields(base):
        v = getattr(base, f.name)
        if f.name == 'substeps':
            changes[f.name] = 3
        elif isinstance(v, tuple):
            changes[f.name] = tuple(x * (1.07 + 0.02 * i) for i, x in enumerate(v))
        elif f.name in ('critical_ratio',):
            changes[f.name] = v * 1.1
        elif f.name in ('laminar_ratio',):
            changes[f.name] = 0.99
        elif f.name in ('sample_period_s', 'ao_hold_s'):
            changes[f.name] = v
        else:
            changes[f.name] = v * 1.07 if v != 0 else 0.01
    changes['sample_period_s'] = 0.0025
    changes['ao_hold_s'] = 0.0025
    return changes


def record_plant():
    arrays, meta = {}, {}
    n = 3000
    t = np.arange(n) * T
    env = np.where(t < 2.0, 0.15, 2.5)                     # small (stick) then large (slip)
    u_a = 5.0 + env * np.sin(2 * np.pi * t / 0.7) + 0.4
    u_b = 5.0 - env * np.sin(2 * np.pi * t / 0.7 + 0.3) + 0.4
    u_a[1200:1300], u_b[1200:1300] = 12.0, -1.0            # beyond the AO range: clipped
    u_a[1300:1400], u_b[1300:1400] = 0.0, 10.0
    u_a[2500:2700], u_b[2500:2700] = 5.0, 5.0              # centred: ports closed
    commands = np.column_stack([u_a, u_b])
    for name, changes in (('default', {}), ('moved', moved_params())):
        params = dataclasses.replace(PlantParams(), **changes)
        plant = Plant(params, n=2, seed=[11, 3])
        rows = [plant.reset().reshape(-1)]
        states = []
        for k in range(n):
            ai = plant.step(np.stack([commands[k], commands[k][::-1]]))
            rows.append(ai.reshape(-1))
            if k % 10:
                continue
            s = plant.state
            states.append(np.concatenate([np.asarray(getattr(s, f.name), dtype=float).reshape(-1)
                                          for f in dataclasses.fields(s)]))
        arrays[f'{name}.ai'] = np.array(rows)
        arrays[f'{name}.state'] = np.array(states)
        meta[name] = {'params': {k: list(v) if isinstance(v, tuple) else v
                                 for k, v in changes.items()}}
    arrays['commands'] = commands
    meta['seed'] = [11, 3]
    meta['state_every'] = 10
    meta['state_fields'] = [f.name for f in dataclasses.fields(plant.state)]
    np.savez_compressed(HERE / 'plant.npz', meta=np.array(json.dumps(meta)), **arrays)


def record_protocol():
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, '-m', 'dualpam_sim.tools.cli', 'experiment', 'paper',
                        '--out', f'{tmp}/out', '--seed', '0', '--repeats', '5', '--no-figures'],
                       check=True)
        (HERE / 'protocol_metrics.csv').write_text(Path(f'{tmp}/out/metrics.csv').read_text())


if __name__ == '__main__':
    record_compensator()
    record_pressure_loop()
    record_plant()
    if '--no-protocol' not in sys.argv:
        record_protocol()
