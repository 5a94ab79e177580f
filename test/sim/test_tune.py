"""``dualpam tune`` end to end on a short search: the space's coordinates, the objective and its
constraint, the search (local workers), and the outputs (the params YAML loads into the
position loop node with --params-file and sets exactly the tuned values)."""
import argparse
import csv
import math

import numpy as np
import pytest
import yaml

from dualpam_bringup import cli
from dualpam_control.core.compound_references import Steps
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_sim.calibration.evaluators import LocalEvaluator
from dualpam_sim.tuning import command, space
from dualpam_sim.tuning.objective import INFEASIBLE, TuneProblem, cost
from dualpam_sim.tuning.search import search

SHORT = dict(protocol=((20.0, 1.0),), cycles=3, repeats=1,
             stability={'steps': Steps((30.0, 40.0), hold_s=0.5)})


def test_unit_coordinates_by_hand():
    ranges = (space.Range('b1_deg_per_s', 0.6, 60.0), space.Range('mu', 0.0, 3.0, log=False))
    # 6 deg/s is one decade of two above 0.6: z = 0.5; mu 0.6 of 3: z = 0.2
    assert np.allclose(space.to_unit(ranges, [6.0, 0.6]), [0.5, 0.2])
    assert space.from_unit(ranges, [0.5, 0.2]) == pytest.approx([6.0, 0.6])
    assert space.from_unit(ranges, [2.0, -1.0]) == pytest.approx([60.0, 0.0])   # clipped
    with pytest.raises(ValueError, match='log range needs low > 0'):
        space.Range('x', 0.0, 1.0)


def test_paper_values_and_configs():
    values = space.paper_values(space.LAW)
    assert values[:3] == [0.06, 6.0, 3.2e4] and values[-2:] == [3.0, 1.0]
    config = space.config_of(('mu', 'kp_max_ratio'), (0.3, 2.0))
    assert config.adaptive.mu == 0.3 and config.adaptive.bounds.kp_max_ratio == 2.0
    with pytest.raises(ValueError, match='b1_deg_per_s'):
        space.config_of(('b1_deg_per_s',), (0.0,))


def test_cost_is_mean_rmse_with_a_hard_stability_constraint():
    assert cost(np.array([1.0, 3.0, -0.1])) == pytest.approx(2.0)
    assert cost(np.array([1.0, 3.0, 0.5])) == pytest.approx(2.0 + INFEASIBLE + 0.5)
    assert cost(np.array([1.0, math.nan, -0.1])) == math.inf


def test_problem_residuals_shape_and_a_ringing_law():
    problem = TuneProblem(('kp0_kpa_per_deg', 'kp_max_ratio'), **SHORT)
    paper = problem.residuals([0.08, 3.0])
    assert paper.shape == (2,) and 0 < paper[0] < 20 and paper[1] < 0    # stable
    # K_P(0) six times the paper's and no room to adapt below it: the twin's loop rings
    # (doc/experiments.md, the gain sweep), which the constraint must flag
    hot = problem.residuals([0.48, 1.0])
    assert hot[1] > 0 and cost(hot) > INFEASIBLE


@pytest.mark.slow
def test_short_search_with_two_workers():
    ranges = (space.Range('kp_max_ratio', 1.5, 6.0, log=False), space.Range('mu', 0.0, 3.0,
                                                                          log=False))
    problem = TuneProblem(tuple(r.name for r in ranges), **SHORT)
    lines = []
    with LocalEvaluator(problem, workers=2) as evaluator:
        result = search(ranges, evaluator, evals=7, popsize=3, seed=3, progress=lines.append)
    assert len(result.costs) == 7 and len(lines) == 2            # start + 2 generations of 3
    assert result.best_cost == min(result.costs) <= result.start_cost
    assert result.start == [3.0, 0.6]
    assert all(1.5 <= v <= 6.0 for v in result.best[:1]) and 0.0 <= result.best[1] <= 3.0


def test_command_end_to_end_and_the_yaml_loads_into_the_node(tmp_path, capsys, context):
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    out = tmp_path / 'tune'
    page = tmp_path / 'page.md'
    page.write_text('<!-- BEGIN GENERATED tune: dualpam tune -->\nstale table\n'
                    '<!-- END GENERATED tune -->\n')
    args = parser.parse_args(['--out', str(out), '--evals', '4', '--popsize', '3',
                              '--workers', '1', '--doc', str(page)])
    ranges, _ = command.build_problem(args)
    problem = TuneProblem(tuple(r.name for r in ranges), **SHORT)
    assert command.run(args, problem, held_out=((15.0, 1.0),)) == 0
    tables = (out / 'tables.md').read_text()
    assert 'RMSE tuned (paper)' in tables and 'Held-out references' in tables
    assert '| 15 | 1 |' in tables and 'stale table' not in page.read_text()
    rows = list(csv.reader(open(out / 'convergence.csv')))
    assert rows[0] == ['evaluation', 'cost_deg', 'best_deg'] and len(rows) == 1 + 4
    assert (out / 'convergence.png').read_bytes()[:4] == b'\x89PNG'
    tuned = yaml.safe_load((out / 'tuned.yaml').read_text())
    values = tuned['/**/position_loop']['ros__parameters']
    assert values['method'] == 'pid_af' and set(values) == {'method'} | set(problem.names)
    from dualpam_control.nodes.position_loop import PositionLoopNode
    node = PositionLoopNode(context=context, namespace='/pam_b', cli_args=[
        '--ros-args', '--params-file', str(out / 'tuned.yaml')])
    try:
        flat = node.compensator.config.flat()
        for name in problem.names:
            assert flat[name] == pytest.approx(values[name], rel=1e-12), name
    finally:
        destroy_nodes([node])


@pytest.mark.parametrize('argv, reason', [
    (['--method', 'pid'], 'only pid_af has an adaptive law to tune'),
    (['--evals', '1'], '--evals must be >= 2'),
    (['--workers', '0'], 'argument --workers: 0 is not a positive integer'),
])
def test_bad_options_are_one_line_and_exit_2(tmp_path, capsys, argv, reason):
    code = cli.main(['tune', '--out', str(tmp_path / 'o'), '--evals', '2', '--cycles', '3']
                    + argv)
    err = capsys.readouterr().err
    assert code == 2 and reason in err and err.count('\n') == 1, err
