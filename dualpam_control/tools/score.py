"""Score recorded runs: paper Sec. IV metrics, a Markdown and a CSV table, PNG plots.

``dualpam score BAG [BAG ...] --out DIR`` reads one bag or the repeats of one experiment.  Per
bag it pairs the reference (``/reference``) and the measured angle (``/joint_states``) of each
sample by their header stamp (the graph stamps both with the sample time; rad on the wire, deg
here), takes K_P(k)/K_P(0) from ``/pam_a/kp`` (by the same stamps), and scores
e = theta_d - theta over the central periods: with the defaults, 7 periods played, the first
and last skipped, the central 5 scored.  Time 0 is the reference's start: with the reference
parameters recorded, the generator they describe is matched to the first samples, so a
recording that began late (up to 2 s, less than half a period) is still aligned; without them
it is the first reference sample.  The period comes from ``--period-s``, or else from the
reference node's parameters recorded in the bag (``period_s`` and ``cycles`` for a sinusoid;
``compound_duration_s`` and ``repeats`` for a compound reference, whose middle play is
scored): the recorder copies the reference node's parameters into the bag's ``custom_data``
when the node appears, and ``/parameter_events`` carries later changes.  ``--window START
END`` scores a time window instead.  A graph run under a namespace (``dualpam main
--namespace arm1``) is scored with ``--namespace arm1``: its topics and reference node.

Each bag becomes a `dualpam_control.evaluation.run_record.RunRecord`, scored and plotted by
the same path as the experiments (`dualpam_control.evaluation.scoring`,
`dualpam_control.evaluation.band_plots`).  Outputs in ``--out``: ``<name>.md`` and
``<name>.csv`` (one row per bag, then the mean of the per-run metrics, as the paper's tables),
``<name>_tracking.png`` (reference and the mean angle with the min-max band over repeats),
``<name>_error.png`` and ``<name>_gain.png`` (K_P(k)/K_P(0)).  A bag that cannot be read or
scored (unreadable, a topic missing or of another type than scoring needs, too short) and a
bad option raise `dualpam_drivers.errors.CommandError` (one line naming the bag or option;
``dualpam`` prints it and exits with code 2) before anything is written.  The outputs are
written all or nothing (`dualpam_control.evaluation.output_files`); SIGINT or SIGTERM while
scoring prints ``dualpam score: interrupted by SIGINT; no output written`` and exits with 130
(143), never as bad data (`dualpam_drivers.interrupts`).

Python API: `score_bags` (scores only) and `score_to_files` (scores, tables, plots), both with
a `ScoreOptions`.
"""
import argparse
import csv
import math
import os
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence, Union

import numpy as np

from dualpam_control.core.reference_config import MAX_DURATION_S
from dualpam_control.evaluation.band_plots import band_pngs
from dualpam_control.evaluation.metrics import METRIC_FIELDS
from dualpam_control.evaluation.output_files import check_output_dir, staged_outputs
from dualpam_control.evaluation.reference_info import recorded_reference, reference_from_params
from dualpam_control.evaluation.run_record import RunRecord
from dualpam_control.evaluation.scoring import (
    RunScore,
    ScoringWindow,
    score_record,
    scoring_window,
)
from dualpam_drivers import units
from dualpam_drivers.bags.reader import Bag, open_bag
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_drivers.namespace_option import add_namespace_option
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.bag_messages import decoded
from dualpam_drivers.topics import in_graph, push_namespace

__all__ = ['DEFAULT_GAIN_TOPIC', 'NEEDED_TYPES', 'ScoreOptions', 'BagScores',
           'reference_parameters', 'reference_start', 'read_run', 'score_bags', 'write_tables',
           'write_plots', 'score_to_files', 'add_arguments', 'run']

DEFAULT_GAIN_TOPIC = wire.side_topic('a', wire.GAIN)
#: A file system path.
PathLike = Union[str, os.PathLike]
_REFERENCE_NODE = '/reference'
_JOINT_STATE = 'sensor_msgs/msg/JointState'
#: The message type scoring needs on each topic it reads (the reference, angle and gain
#: topics are JointState; the recorded parameter changes are ParameterEvent).
NEEDED_TYPES = {'reference': _JOINT_STATE, 'angle': _JOINT_STATE, 'gain': _JOINT_STATE,
                '/parameter_events': 'rcl_interfaces/msg/ParameterEvent'}


@dataclass(frozen=True)
class ScoreOptions:
    """How bags are scored (the options of ``dualpam score``).

    Attributes
    ----------
    period_s : float, optional
        Reference period, s (default: from the reference parameters recorded in the bag).
    total_periods : int, optional
        Periods played (default: the reference's, or 7 with `period_s`).
    skip_periods : int
        Periods skipped at each end.
    window_s : (float, float), optional
        Score this time window [start, end), s, instead of central periods.
    reference_topic, angle_topic : str
        Reference and measured angle topics (`sensor_msgs/JointState`, rad).
    gain_topic : str
        K_P topic (JointState with ``kp_amplification``); '' for none.
    reference_node : str
        The reference node whose recorded parameters describe the reference.

    `in_namespace` gives the topics and node of a graph run under a namespace.
    """

    period_s: Optional[float] = None
    total_periods: Optional[int] = None
    skip_periods: int = 1
    window_s: Optional[tuple[float, float]] = None
    reference_topic: str = wire.REFERENCE
    angle_topic: str = wire.JOINT_STATES
    gain_topic: str = DEFAULT_GAIN_TOPIC
    reference_node: str = _REFERENCE_NODE

    @classmethod
    def in_namespace(cls, namespace: str, **options) -> 'ScoreOptions':
        """The options for a bag of the graph in `namespace` ('/': the defaults); `options`
        as the fields (a topic given there wins)."""
        return cls(**{'reference_topic': in_graph(namespace, wire.REFERENCE),
                      'angle_topic': in_graph(namespace, wire.JOINT_STATES),
                      'gain_topic': in_graph(namespace, DEFAULT_GAIN_TOPIC),
                      'reference_node': push_namespace(namespace, _REFERENCE_NODE), **options})

    def __post_init__(self) -> None:
        """Refuse inconsistent options (ValueError naming the command-line option)."""
        if self.period_s is not None:
            if not _finite(self.period_s) or not 0 < self.period_s <= MAX_DURATION_S:
                raise ValueError(f'--period-s must be > 0 and <= {MAX_DURATION_S:g} s, got '
                                 f'{self.period_s!r}')
        if self.total_periods is not None:
            _check_count('--total-periods', self.total_periods, 1)
        _check_count('--skip-periods', self.skip_periods, 0)
        if self.total_periods is not None and self.total_periods - 2 * self.skip_periods < 1:
            raise ValueError(f'--total-periods {self.total_periods} with --skip-periods '
                             f'{self.skip_periods} leaves no period to score')
        if self.window_s is not None:
            start, end = self.window_s
            if not (_finite(start) and _finite(end) and start < end):
                raise ValueError(f'--window START_S END_S must be finite with START_S < END_S '
                                 f'(s), got {start!r} {end!r}')
        for option, topic in (('--reference-topic', self.reference_topic),
                              ('--angle-topic', self.angle_topic)):
            if not topic:
                raise ValueError(f'{option} must name a topic')


def _finite(value: object) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _check_count(option: str, value: object, lowest: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < lowest:
        raise ValueError(f'{option} must be an integer >= {lowest}, got {value!r}')


@dataclass(frozen=True)
class BagScores:
    """The scored bags of one call.

    Attributes
    ----------
    runs : tuple of RunScore
        One per bag, in order (``run.record.source`` is the bag's path).
    mean : dict
        Mean over runs of each metric (`METRIC_FIELDS`, deg and deg^2) and of
        ``kp_amplification_max``.
    description : str
        The scoring window, e.g. ``periods 2-6 of 7 x 8 s``.
    outputs : tuple of str
        Files written (empty for `score_bags`).
    """

    runs: tuple[RunScore, ...]
    mean: dict
    description: str
    outputs: tuple[str, ...] = ()

    def metrics_line(self) -> str:
        """One line: how many runs, the scored periods and the mean metrics."""
        m = self.mean
        return (f'scored {len(self.runs)} run(s), {self.description}: MAE {m["mae_deg"]:.3g} '
                f'deg, RMSE {m["rmse_deg"]:.3g} deg, e_max {m["e_max_deg"]:.3g} deg, '
                f'e_min {m["e_min_deg"]:.3g} deg, Var {m["var_deg2"]:.3g} deg^2')

    def summary(self) -> str:
        """What ``dualpam score`` prints: the metrics line, then the files written."""
        return '\n'.join([self.metrics_line(), *(f'  {path}' for path in self.outputs)])


def _stamped(bag, topic, value):
    """``(stamps_ns, values)`` of a stamped topic, one entry per distinct stamp (first kept)."""
    stamps, values, seen = [], [], set()
    for _, msg in decoded(bag, topic):
        stamp = wire.stamp_ns(msg.header)
        if stamp in seen:
            continue   # a repeated sample (lockstep retransmission)
        seen.add(stamp)
        stamps.append(stamp)
        values.append(value(msg))
    order = np.argsort(stamps, kind='stable')
    return np.asarray(stamps, dtype=np.int64)[order], np.asarray(values, dtype=float)[order]


def _kp_amplification(msg):
    names = list(msg.name)
    if 'kp_amplification' in names:
        i = names.index('kp_amplification')
        return msg.position[i] if i < len(msg.position) else math.nan
    return msg.position[0] if len(msg.position) else math.nan


# rcl_interfaces/ParameterValue type -> field holding the value (arrays are not needed here).
_PARAMETER_FIELDS = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value'}


def _parameter_value(value):
    field = _PARAMETER_FIELDS.get(value.type)
    return getattr(value, field) if field else None


def _from_text(text):
    if not isinstance(text, str):
        return text             # a foreign bag's custom_data: the node's validation judges it
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    return {'true': True, 'false': False}.get(text, text)


def reference_parameters(bag: Bag, node: str = _REFERENCE_NODE) -> dict:
    """The reference node's parameters recorded in the bag.

    First the snapshot the recorder copied into ``custom_data`` (keys ``<node>.<name>``), then
    every change in the recorded ``/parameter_events`` in order (the latest value wins).
    """
    prefix = node + '.'
    params = {k[len(prefix):]: _from_text(v) for k, v in bag.custom_data.items()
              if isinstance(k, str) and k.startswith(prefix)}
    if '/parameter_events' not in bag.topics:
        return params
    _require_type(bag, '/parameter_events', NEEDED_TYPES['/parameter_events'])
    for _, event in decoded(bag, '/parameter_events'):
        if event.node != node:
            continue
        for p in list(event.new_parameters) + list(event.changed_parameters):
            params[p.name] = _parameter_value(p.value)
    return params


_ALIGN_SAMPLES = 200
_ALIGN_TOL_DEG = 1e-6


def reference_start(path: str, stamps_ns: np.ndarray, theta_d_deg: np.ndarray, params: Mapping,
                    max_lag_s: float = 2.0) -> tuple[int, str]:
    """Stamp (ns) of the reference's t = 0, and how it was found.

    With the reference's parameters recorded, the generator they describe is matched to the
    first recorded samples (a reference held at its start value until ``~/start`` begins at
    the last held sample): if the recording began after the reference started, the lag is
    found by search (up to ``max_lag_s``, less than half a sinusoid period).  Without
    parameters, t = 0 is the first reference sample.
    """
    gen = reference_from_params(params)
    if gen is None:
        return int(stamps_ns[0]), 'the first reference sample'
    moving = np.nonzero(theta_d_deg != theta_d_deg[0])[0]
    i0 = max(int(moving[0]) - 1, 0) if len(moving) else 0
    s = stamps_ns[i0:i0 + _ALIGN_SAMPLES]
    rel = (s - s[0]) / 1e9
    target = theta_d_deg[i0:i0 + _ALIGN_SAMPLES]

    def residual(lags):
        t = (rel[None, :] + np.asarray(lags, dtype=float)[:, None]).ravel()
        return np.abs(np.asarray(gen.value(t)).reshape(len(lags), -1) - target).max(axis=1)

    if residual([0.0])[0] < _ALIGN_TOL_DEG:
        return int(s[0]), 'the reference start'
    if params.get('kind', 'sinusoid') == 'sinusoid' and params.get('period_s'):
        max_lag_s = min(max_lag_s, 0.45 * float(params['period_s']))
    lags = np.arange(1, int(max_lag_s / 1e-4) + 1) * 1e-4
    best = lags[np.argmin(np.concatenate([residual(c) for c in np.array_split(lags, 50)]))]
    fine = best + np.arange(-100, 101) * 1e-6
    fine = fine[fine > 0]
    res = residual(fine)
    lag = fine[np.argmin(res)]
    if res.min() > 1e-3:
        raise CommandError(f"{path}: the recorded reference does not follow its recorded "
                           'parameters near its start (recording started too late?); give '
                           '--window to score anyway')
    return int(s[0] - round(lag * 1e9)), f'the reference start ({lag:.4f} s before the bag)'


def _require_type(bag: Bag, topic: str, needed: str) -> None:
    """CommandError unless `topic` of `bag` was recorded as type `needed`."""
    recorded = bag.topics[topic].type
    if recorded != needed:
        raise CommandError(f"{bag.path}: topic '{topic}' is {recorded or 'of no type'}; "
                           f'scoring needs {needed}')


def read_run(path: PathLike, options: Optional[ScoreOptions] = None) -> RunRecord:
    """Read one run from a bag as a `RunRecord` (theta_d, theta in deg; K_P/K_P(0) by stamp,
    NaN where a sample has none; t from the reference's start, s).

    Raises
    ------
    CommandError
        With a one-line reason (`dualpam_drivers.bags.reader.BagError` for an unreadable bag).
    """
    opts = ScoreOptions() if options is None else options
    with open_bag(path) as bag:
        for topic in (opts.reference_topic, opts.angle_topic):
            if topic not in bag.topics:
                raise CommandError(f"{path}: no topic '{topic}' (recorded: "
                                   f"{', '.join(sorted(bag.topics)) or 'none'})")
        _require_type(bag, opts.reference_topic, NEEDED_TYPES['reference'])
        _require_type(bag, opts.angle_topic, NEEDED_TYPES['angle'])
        gain = None
        if opts.gain_topic and opts.gain_topic in bag.topics:
            _require_type(bag, opts.gain_topic, NEEDED_TYPES['gain'])
        ref_ns, theta_d = _stamped(bag, opts.reference_topic, wire.first_position)
        ang_ns, theta = _stamped(bag, opts.angle_topic, wire.first_position)
        if opts.gain_topic and opts.gain_topic in bag.topics:
            gain = _stamped(bag, opts.gain_topic, _kp_amplification)
        params = reference_parameters(bag, opts.reference_node)
    if len(ref_ns) == 0:
        raise CommandError(f"{path}: no message on '{opts.reference_topic}'")
    common, i_ref, i_ang = np.intersect1d(ref_ns, ang_ns, assume_unique=True,
                                          return_indices=True)
    if len(common) == 0:
        raise CommandError(f"{path}: no sample of '{opts.angle_topic}' has the stamp of a "
                           'reference sample')
    t0, origin = reference_start(path, ref_ns, units.rad_to_deg(theta_d), params)
    kp_amp = None
    if gain is not None:
        kp_amp = np.full(len(common), math.nan)
        _, i_common, i_kp = np.intersect1d(common, gain[0], assume_unique=True,
                                           return_indices=True)
        kp_amp[i_common] = gain[1][i_kp]
    return RunRecord(t_s=(common - t0) / 1e9, theta_d_deg=units.rad_to_deg(theta_d[i_ref]),
                     theta_deg=units.rad_to_deg(theta[i_ang]), kp_amplification=kp_amp,
                     stamp_ns=common, reference=recorded_reference(params),
                     source=os.fspath(path), time_origin=origin)


def _window(record: RunRecord, opts: ScoreOptions) -> ScoringWindow:
    """The scoring window of a bag's run under `opts` (CommandError if there is none)."""
    if opts.window_s is None and opts.period_s is None and record.reference.period_s is None:
        raise CommandError(f'{record.source}: no reference period: give --period-s (or '
                           '--window); the bag holds no parameters of node '
                           f"'{opts.reference_node}'")
    try:
        return scoring_window(record.reference, window_s=opts.window_s, period_s=opts.period_s,
                              total_periods=opts.total_periods, skip_periods=opts.skip_periods)
    except ValueError as exc:
        raise CommandError(f'{record.source}: {exc}') from None


def score_bags(paths: Sequence[PathLike], options: Optional[ScoreOptions] = None) -> BagScores:
    """Read and score each bag (see the module docstring); nothing is written.

    Raises
    ------
    CommandError
        With a one-line reason naming the bag, for the first bag that cannot be read or scored.
    """
    opts = ScoreOptions() if options is None else options
    runs = []
    for path in paths:
        with np.errstate(all='ignore'):    # non-finite data is refused below, not warned about
            record = read_run(path, opts)
            try:
                run_score = score_record(record, _window(record, opts))
            except ValueError as exc:      # ScoringError included
                raise CommandError(f'{path}: {exc}') from None
        if not all(math.isfinite(v) for v in run_score.metrics.as_dict().values()):
            raise CommandError(f'{path}: non-finite samples inside the scored window')
        runs.append(run_score)
    mean = {f: float(np.mean([r.metrics.as_dict()[f] for r in runs])) for f in METRIC_FIELDS}
    mean['kp_amplification_max'] = float(np.mean([r.kp_amplification_max for r in runs]))
    return BagScores(tuple(runs), mean, runs[-1].window.description if runs else '')


def _rows(scores: BagScores) -> list[dict]:
    rows = []
    for run_score in scores.runs:
        row = {'bag': run_score.record.source, 'samples': int(run_score.mask.sum())}
        row.update(run_score.metrics.as_dict())
        row['kp_amplification_max'] = run_score.kp_amplification_max
        rows.append(row)
    rows.append({'bag': 'mean', 'samples': '', **scores.mean})
    return rows


def write_tables(scores: BagScores, out_dir: PathLike, name: str = 'score') -> tuple[str, str]:
    """Write ``<name>.csv`` and ``<name>.md`` into `out_dir`; returns their paths."""
    rows = _rows(scores)
    fields = ['bag', 'samples', *METRIC_FIELDS, 'kp_amplification_max']
    csv_path = os.path.join(out_dir, f'{name}.csv')
    with open(csv_path, 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)   # floats in full precision (Python's shortest repr)
    md_path = os.path.join(out_dir, f'{name}.md')
    heads = ['bag', 'samples', 'MAE (deg)', 'RMSE (deg)', 'e_max (deg)', 'e_min (deg)',
             'Var (deg^2)', 'max K_P/K_P(0)']
    origins = sorted({run_score.record.time_origin for run_score in scores.runs})
    lines = [f'# Tracking error, {scores.description}', '',
             f"Time 0 of each run: {'; '.join(origins)}.", '',
             '| ' + ' | '.join(heads) + ' |', '|' + '---|' * len(heads)]
    for row in rows:
        cells = [str(row['bag']), str(row['samples'])] + [
            f"{row[f]:.3g}" for f in (*METRIC_FIELDS, 'kp_amplification_max')]
        lines.append('| ' + ' | '.join(cells) + ' |')
    with open(md_path, 'w', encoding='utf-8') as f:
        f.write('\n'.join(lines) + '\n')
    return csv_path, md_path


def write_plots(scores: BagScores, out_dir: PathLike, name: str = 'score') -> list[str]:
    """Write the tracking, error and gain PNGs over the first run's scored times; their paths."""
    first = scores.runs[0]
    paths = band_pngs([r.record for r in scores.runs], first.record.t_s[first.mask],
                      f'{len(scores.runs)} run(s), {scores.description}', out_dir, name)
    return [os.fspath(p) for p in paths]


def score_to_files(bags: Sequence[PathLike], out_dir: PathLike, *, name: str = 'score',
                   plots: bool = True, options: Optional[ScoreOptions] = None) -> BagScores:
    """Score `bags` and write ``<name>.csv``, ``<name>.md`` and (with `plots`) the three PNGs
    into `out_dir` (created once the bags have scored); returns the scores with the files.

    Raises
    ------
    CommandError
        With a one-line reason, before anything is written, if a bag cannot be scored or
        `out_dir` cannot be an output directory; the files are written all or nothing.
    """
    _check_name(name)
    check_output_dir(out_dir)
    scores = score_bags(bags, options)
    with staged_outputs(out_dir) as stage:
        staged = list(write_tables(scores, stage, name))
        if plots:
            staged += write_plots(scores, stage, name)
    outputs = tuple(os.path.join(out_dir, os.path.basename(p)) for p in staged)
    return BagScores(scores.runs, scores.mean, scores.description, outputs)


def _check_name(name: str) -> None:
    if not name or name.startswith('.') or os.sep in name or (os.altsep and os.altsep in name):
        raise CommandError(f"--name must be a plain file name stem, got '{name}'")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam score``."""
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='bag directories (or .mcap files): one run or repeats of one run')
    parser.add_argument('--out', default='score', help='output directory')
    parser.add_argument('--name', default='score', help='file name stem of the outputs')
    parser.add_argument('--period-s', type=float, default=None,
                        help='reference period, s (default: from /parameter_events in the bag)')
    parser.add_argument('--total-periods', type=int, default=None,
                        help='periods played (default: the reference cycles, or 7)')
    parser.add_argument('--skip-periods', type=int, default=1,
                        help='periods skipped at each end')
    parser.add_argument('--window', type=float, nargs=2, metavar=('START_S', 'END_S'),
                        help='score this time window instead of central periods, s')
    add_namespace_option(parser, help="the recorded graph's namespace (dualpam main|sim "
                                      '--namespace): its topics and reference node; default: '
                                      'the root')
    parser.add_argument('--reference-topic', default=None,
                        help=f'reference angle topic (JointState, rad; default {wire.REFERENCE} '
                             'in the namespace)')
    parser.add_argument('--angle-topic', default=None,
                        help=f'measured angle topic (JointState, rad; default '
                             f'{wire.JOINT_STATES} in the namespace)')
    parser.add_argument('--gain-topic', default=None,
                        help="K_P topic (JointState with 'kp_amplification'; default "
                             f"{DEFAULT_GAIN_TOPIC} in the namespace); '' for none")
    parser.add_argument('--no-plots', action='store_true', help='tables only')


def run(args: argparse.Namespace) -> int:
    """``dualpam score``: score, write, print the summary; returns 0, or 130/143 when
    interrupted by SIGINT/SIGTERM (raises CommandError for bad input)."""
    try:
        topics = {name: value for name, value in (
            ('reference_topic', args.reference_topic), ('angle_topic', args.angle_topic),
            ('gain_topic', args.gain_topic)) if value is not None}
        options = ScoreOptions.in_namespace(
            args.namespace, period_s=args.period_s, total_periods=args.total_periods,
            skip_periods=args.skip_periods,
            window_s=None if args.window is None else tuple(args.window), **topics)
    except ValueError as exc:
        raise CommandError(str(exc)) from None

    def work() -> int:
        scores = score_to_files(args.bags, args.out, name=args.name, plots=not args.no_plots,
                                options=options)
        print(scores.summary())
        return 0

    return run_interruptible('dualpam score', work)
