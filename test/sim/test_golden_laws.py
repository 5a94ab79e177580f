"""The per-sample laws against golden outputs recorded before they became one source.

test/data/golden/ holds traces that the code of commit 8e32dfc gave (its
test/data/golden/record.py wrote them; the laws were then numpy batch classes plus scalar
copies kept equal by differential tests): the compensator, the pressure loop and the plant on
inputs that reach every branch: jittered, repeated, out-of-order and non-finite stamps and
samples; both pressure limits; the leak, the ceiling and the step guard of the bounded law;
the paper-exact law; method and gain switches; stick and slip of every friction element;
every `PlantParams` field moved off its default.  The one source does the same arithmetic
in the same order, so it must give the same numbers to the bit (the plant's state to 1e-9
relative: numpy's SIMD ``pow`` and the C library's differ in the last bit), and the
protocol's metrics.csv (seed 0, 5 repeats) digit for digit.
"""
import csv
import dataclasses
import json

import numpy as np
import pytest

from dualpam_control.core.compensator import Compensator, CompensatorConfig
from dualpam_control.core.outer_loop import PressureLimits
from dualpam_control.core.pressure_loop import PressureLoop, PressureLoopGains
from dualpam_sim.experiments.paper import metrics_rows, run_protocol
from dualpam_sim.experiments.report import write_metrics_csv
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.plant import Plant

from helpers import DATA

GOLDEN = DATA / 'golden'


def _load(name):
    data = np.load(GOLDEN / f'{name}.npz')
    return data, json.loads(str(data['meta']))


def _compensator_trace(meta, inputs):
    flat, events = meta['config'], {int(k): v for k, v in meta['events'].items()}
    comp = Compensator(CompensatorConfig.from_flat(flat), PressureLimits(**meta['limits']))
    rows = []
    for k, (t, theta_d, theta) in enumerate(inputs):
        if k in events:
            kind, value = events[k]
            if kind == 'method':
                comp.set_method(value)
            elif kind == 'config':
                comp.set_config(CompensatorConfig.from_flat(
                    {**flat, 'method': comp.config.method.value, **value}))
            else:
                comp.reset()
        s = comp.update(t, theta_d, theta)
        rows.append([*s.p_ref_kpa, float(s.kp_kpa_per_deg), float(s.d1_deg_per_s),
                     float(s.d2_deg_per_s2), *s.dp_fb_kpa, *s.dp_ff_kpa, float(s.fault)])
    return np.array(rows)


COMPENSATOR, COMPENSATOR_META = _load('compensator')


@pytest.mark.parametrize('scenario', [k for k in COMPENSATOR_META if k != 'columns'])
def test_compensator_matches_the_golden_trace(scenario):
    got = _compensator_trace(COMPENSATOR_META[scenario], COMPENSATOR[f'{scenario}.inputs'])
    want = COMPENSATOR[f'{scenario}.outputs']
    np.testing.assert_array_equal(got, want)                 # the same arithmetic: bit for bit


PRESSURE, PRESSURE_META = _load('pressure_loop')


@pytest.mark.parametrize('scenario', ['paper', 'strong_pid'])
def test_pressure_loop_matches_the_golden_trace(scenario):
    meta = PRESSURE_META[scenario]
    events = {int(k): v for k, v in meta['events'].items()}
    loop = PressureLoop(PressureLoopGains(**meta['gains']))
    rows = []
    for k, (p_ref, p, dt) in enumerate(PRESSURE['inputs']):
        if k in events:
            kind, value = events[k]
            if kind == 'gains':
                loop.gains = PressureLoopGains(**value)
            else:
                loop.reset()
        v = loop.update(p_ref, p, dt)
        rows.append([float(v), float(loop.p_term_v), float(loop.i_term_v),
                     float(loop.d_term_v), float(loop.fault)])
    np.testing.assert_array_equal(np.array(rows), PRESSURE[f'{scenario}.outputs'])


PLANT, PLANT_META = _load('plant')
#: PlantParams fields added after the golden outputs were recorded (at their defaults they
#: leave the step as it was; their own tests: test/sim/test_plant_components.py).
ADDED_SINCE = {'friction_rate_n_s_per_pa_m'}


@pytest.mark.parametrize('scenario', ['default', 'moved'])
def test_plant_matches_the_golden_trace(scenario):
    changes = {k: tuple(v) if isinstance(v, list) else v
               for k, v in PLANT_META[scenario]['params'].items()}
    if scenario == 'moved':                              # every field off its default
        assert set(changes) | ADDED_SINCE == {f.name for f in dataclasses.fields(PlantParams)}
    plant = Plant(dataclasses.replace(PlantParams(), **changes), n=2,
                  seed=tuple(PLANT_META['seed']))
    ai, states = [plant.reset().reshape(-1)], []
    for k, command in enumerate(PLANT['commands']):
        ai.append(plant.step(np.stack([command, command[::-1]])).reshape(-1))
        if k % PLANT_META['state_every'] == 0:
            s = plant.state
            states.append(np.concatenate([np.asarray(getattr(s, name), dtype=float).reshape(-1)
                                          for name in PLANT_META['state_fields']]))
    np.testing.assert_array_equal(np.array(ai), PLANT[f'{scenario}.ai'])
    # the state to 1e-9 relative: numpy's SIMD pow (the friction's normal load) and the C
    # library's differ in the last bit (seen: 5e-11 at most); the volts are the same
    np.testing.assert_allclose(np.array(states), PLANT[f'{scenario}.state'], rtol=1e-9,
                               atol=1e-300)


def test_the_protocol_gives_the_golden_metrics(tmp_path):
    """The whole protocol (135 runs, seed 0, 5 repeats) through the batch closed loop: the
    metrics.csv of the code before the one source, digit for digit."""
    rows = metrics_rows(run_protocol(repeats=5, seed=0))
    write_metrics_csv(tmp_path / 'metrics.csv', rows)
    got = list(csv.reader((tmp_path / 'metrics.csv').open()))
    want = list(csv.reader((GOLDEN / 'protocol_metrics.csv').open()))
    assert got[0] == want[0] and len(got) == len(want) == 136
    assert got == want
