"""The fit's machinery on a problem with a known answer: CMA-ES on the non-smooth parameter,
least squares on the smooth one, evaluations in this process or in worker processes."""
from dataclasses import dataclass

import numpy as np
import pytest

from dualpam_sim.calibration import parameters
from dualpam_sim.calibration.evaluators import LocalEvaluator
from dualpam_sim.calibration.fit import fit
from dualpam_sim.physics.params import PlantParams

ROWS = parameters.parse_names(['plate_stiffness_nm_per_rad', 'friction_slip_n_per_pa',
                               'friction_stiffness_n_per_m'])
TRUTH = np.array([2.7, 1.7e-5, 1.3e6])


@dataclass(frozen=True)
class Bowl:
    """Residuals that vanish at TRUTH: smooth in the stiffness, staircases in the friction."""

    rows: tuple = ROWS
    base: PlantParams = PlantParams()

    def residuals(self, values):
        k, mu, kf = values
        step = np.floor((mu - TRUTH[1]) / 1e-7) * 1e-7 / 1e-6      # non-smooth: steps of 1e-7
        step_k = np.floor((kf - TRUTH[2]) / 1e3) * 1e3 / 1e4
        return np.array([(k - TRUTH[0]) / 0.1, 3 * (k - TRUTH[0]) / 0.1, step, 0.5 * step,
                         step_k])


@pytest.mark.slow
@pytest.mark.parametrize('workers', [1, 2])
def test_fit_finds_both_kinds_of_parameter(workers):
    lines = []
    with LocalEvaluator(Bowl(), workers) as evaluator:
        result = fit(Bowl(), evaluator, seed=3, cma_evals=150, lsq_steps=8,
                     progress=lines.append)
    assert result.best[0] == pytest.approx(TRUTH[0], rel=1e-3)
    assert result.best[1] == pytest.approx(TRUTH[1], abs=3e-7)
    assert result.best[2] == pytest.approx(TRUTH[2], abs=3e4)
    assert result.best_cost < 1e-3 * result.start_cost
    stages = [e.stage for e in result.history]
    assert stages[0] == 'start' and 'cma' in stages and 'least_squares' in stages
    assert stages.index('least_squares') > max(i for i, s in enumerate(stages) if s == 'cma')
    for e in result.history:                                    # bounds are kept
        assert all(r.lower <= v <= r.upper for r, v in zip(ROWS, e.values))
    assert any('CMA-ES generation 1' in line for line in lines)
    assert any('least squares' in line for line in lines)


def test_same_seed_same_path():
    runs = []
    for _ in range(2):
        with LocalEvaluator(Bowl(), 1) as evaluator:
            runs.append(fit(Bowl(), evaluator, seed=5, cma_evals=12, lsq_steps=2, progress=None))
    assert [e.values for e in runs[0].history] == [e.values for e in runs[1].history]


def test_a_single_non_smooth_parameter_is_searched_within_its_bounds():
    one_row = ROWS[1:2]

    @dataclass(frozen=True)
    class Line:
        rows: tuple = one_row
        base: PlantParams = PlantParams()

        def residuals(self, values):
            return np.array([np.floor((values[0] - 1.5e-5) / 1e-7) * 1e-2])

    with LocalEvaluator(Line(), 1) as evaluator:
        result = fit(Line(), evaluator, cma_evals=30, lsq_steps=0, progress=None)
    assert result.best[0] == pytest.approx(1.5e-5, abs=3e-7)
    assert all(one_row[0].lower <= e.values[0] <= one_row[0].upper for e in result.history)


def test_a_global_search_moves_the_smooth_parameter_in_the_cma_stage():
    """With `global_search` the CMA-ES stage varies the stiffness too (it is held without);
    least squares still follows."""
    for global_search in (False, True):
        with LocalEvaluator(Bowl(), 1) as evaluator:
            result = fit(Bowl(), evaluator, seed=5, cma_evals=20, lsq_steps=2, progress=None,
                         global_search=global_search)
        cma_stiffness = {e.values[0] for e in result.history if e.stage == 'cma'}
        assert (len(cma_stiffness) > 1) == global_search, cma_stiffness
        assert 'least_squares' in [e.stage for e in result.history]
