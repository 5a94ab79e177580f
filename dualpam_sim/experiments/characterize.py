"""Hysteresis characterisation of the simulated actuator: paper Sec. II-B protocols (a) and (b).

PAM B's valve stays at 0 V (exhaust: B vented throughout). PAM A's pressure follows a
triangular wave of shrinking amplitude, tracked by the inner pressure loop of the control core
(`dualpam_control.core.pressure_loop.PressureLoop`, the paper's gains); angle and pressure are read
back through the AI channels as the rig would record them. Then the dead-zone detection of
`dualpam_sim.experiments.deadzone` (the paper's Algorithm 1) runs on every loop.

Waveforms (ours; the paper shows them only as a figure), pressures in kPa gauge:

- (a) from rest (both PAMs vented, angle 0): 0 -> A_k -> 0 for k = 0..cycles-1, with
  A_k = 420, 360, 300, ... kPa (``--first-amplitude-kpa``, shrinking by ``--decrement-kpa``).
- (b) from A pre-pressurised to 420 kPa (held 5 s first): 420 -> 420 - A_k -> 420 with the
  same A_k (the first loop reaches down to atmosphere); the smallest angle recorded is taken
  as zero.

Each cycle lasts ``--period-s`` (60 s: at most 14 kPa/s, quasi-static); every protocol is run
again at ``--slow-factor`` times the period to check that the loops do not depend on speed,
all on one actuator (one draw of the per-run plant variation).

Outputs in ``--out DIR``: ``deadzones.csv`` (one row per protocol, period and loop: pressure
and angle range, mean gradient, top and bottom dead-zone widths in kPa),
``loops_a.png``, ``loops_b.png`` (angle against pressure, dead-zones highlighted) and, with
7 or more loops per protocol, ``trends.csv``: whether each trend of Sec. II-B holds, with its
margin (`dualpam_sim.experiments.hysteresis_trends`; also printed; with fewer, an earlier
run's ``trends.csv`` there is removed, as it would not describe these runs).  With
``--doc PAGE`` the dead-zone table and the trends also go, as Markdown, into the generated
block ``characterize-table`` of that page.  Each protocol's run is a
`dualpam_control.evaluation.run_record.RunRecord` (open loop: no reference angle).
"""
import argparse
import csv
import os
from dataclasses import dataclass
from typing import Iterable, Mapping, Optional, Sequence

import numpy as np

from dualpam_control.core.pressure_loop import PressureLoop
from dualpam_control.core.references import ShrinkingTriangle
from dualpam_control.evaluation.output_files import check_output_dir, staged_outputs
from dualpam_control.evaluation.reference_info import describe_reference
from dualpam_control.evaluation.run_record import RunRecord
from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_sim.experiments import deadzone, hysteresis_trends
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import add_plant_params_option, plant_params_from_args
from dualpam_sim.physics.plant import Plant
from dualpam_sim.tools.arguments import seed
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block

__all__ = ['CSV_COLUMNS', 'PRESSURE_B_START_KPA', 'VENT_V', 'DOC_BLOCK', 'Protocol',
           'ProtocolRun', 'protocols', 'run_protocols', 'rows', 'write_csv', 'write_trends_csv',
           'deadzone_table', 'trends_table', 'plot_loops', 'add_arguments', 'run']

#: Columns of deadzones.csv.
CSV_COLUMNS = ('protocol', 'period_s', 'loop', 'p_min_kpa', 'p_max_kpa', 'theta_min_deg',
               'theta_max_deg', 'grad_ave_deg_per_kpa', 'top_width_kpa', 'bottom_width_kpa')
#: Pressure at which protocol (b) starts, kPa gauge (paper Sec. II-B).
PRESSURE_B_START_KPA = 420.0
#: Valve command that holds PAM B at atmosphere, V (full stroke to exhaust).
VENT_V = 0.0
#: Generated block of the manual that ``--doc`` rewrites.
DOC_BLOCK = 'characterize-table'


@dataclass(frozen=True)
class Protocol:
    """One open-loop run: a pressure wave for PAM A and how to read its angle."""

    name: str                 #: 'a' or 'b'
    wave: ShrinkingTriangle   #: pressure reference of A, kPa gauge
    settle_s: float           #: time A is held at the wave's start value first, s
    zero_at_min: bool         #: take the smallest recorded angle as zero (protocol (b))


@dataclass(frozen=True, eq=False)
class ProtocolRun:
    """A protocol, its recorded run (from the wave's start, after settling) and its dead-zones.

    ``record.p_kpa[:, 0]`` is PAM A's measured pressure (kPa gauge) and ``record.theta_deg``
    the angle (deg, zeroed at its minimum for protocol (b)) that the dead-zones are found on.
    """

    protocol: Protocol
    record: RunRecord
    zones: deadzone.DeadZoneResult


def protocols(period_s: float = 60.0, cycles: int = 7, first_amplitude_kpa: float = 420.0,
              decrement_kpa: float = 60.0, settle_s: float = 5.0) -> tuple[Protocol, Protocol]:
    """Protocols (a) and (b) with the given cycle period (s) and amplitudes (kPa)."""
    wave_a = ShrinkingTriangle(0.0, first_amplitude_kpa, period_s, cycles, decrement=decrement_kpa)
    wave_b = ShrinkingTriangle(PRESSURE_B_START_KPA, first_amplitude_kpa, period_s, cycles,
                               decrement=decrement_kpa, sign=-1)
    return (Protocol('a', wave_a, 0.0, False), Protocol('b', wave_b, settle_s, True))


def run_protocols(protocol_list: Sequence[Protocol], params: Optional[PlantParams] = None,
                  seed: int = 0) -> list[ProtocolRun]:
    """Run the protocols open loop, all at once; one `ProtocolRun` each.

    Every protocol runs on the same actuator (the first run's draw of the per-run stiffness and
    friction variation), so that protocols and periods are compared on one plant; each has its
    own sensor noise.  PAM A's pressure loop tracks the wave; PAM B's valve stays at `VENT_V`.
    The records hold the measured pressures of (A, B), A's pressure reference (B's is NaN:
    none), the valve volts, and the angle.
    """
    params = PlantParams() if params is None else params
    T = params.sample_period_s
    n = len(protocol_list)
    settle = np.array([int(round(p.settle_s / T)) for p in protocol_list])
    length = np.array([int(round(p.wave.duration_s / T)) + 1 for p in protocol_list])
    total = int((settle + length).max())
    k = np.arange(total)
    p_ref = np.empty((total, n))
    for i, prot in enumerate(protocol_list):
        t_wave = np.clip(k - settle[i], 0, length[i] - 1) * T
        p_ref[:, i] = prot.wave.value(t_wave)
    plant = Plant(params, n=n, seed=seed)
    drawn = plant.state
    plant.set_variation(drawn.stiffness_scale[0], drawn.friction_scale[0])
    loop = PressureLoop(shape=(n,))
    ao = np.full((n, 2), VENT_V)
    p_meas = np.empty((total, n, 2))
    angle = np.empty((total, n))
    valve = np.empty((total, n, 2))
    ai = plant.read()
    for j in range(total):
        p_meas[j] = scaling.volts_to_pressure_kpa(ai[:, 1:])
        angle[j] = scaling.volts_to_angle_deg(ai[:, 0])
        ao[:, 0] = loop.update(p_ref[j], p_meas[j, :, 0], T)
        valve[j] = ao
        ai = plant.step(ao)
    runs = []
    for i, prot in enumerate(protocol_list):
        sel = slice(settle[i], settle[i] + length[i])
        p, th = p_meas[sel, i], angle[sel, i]
        if prot.zero_at_min:
            th = th - th.min()
        ref = np.stack([p_ref[sel, i], np.full(length[i], np.nan)], axis=-1)
        hold = f' (after {prot.settle_s:g} s at {prot.wave.start:g} kPa)' if settle[i] else ''
        record = RunRecord(
            t_s=np.arange(length[i]) * T, theta_deg=th, p_kpa=p, p_ref_kpa=ref,
            valve_v=valve[sel, i], reference=describe_reference(prot.wave), seed=seed,
            source=f'characterize protocol ({prot.name}), open loop, PAM B vented',
            time_origin=f'the start of the pressure wave{hold}')
        runs.append(ProtocolRun(prot, record, deadzone.detect_dead_zones(p[:, 0], th)))
    return runs


def rows(runs: Iterable[ProtocolRun]) -> list[dict]:
    """CSV rows (dicts with CSV_COLUMNS) of every loop of every run."""
    out = []
    for protocol_run in runs:
        prot = protocol_run.protocol
        for lp in protocol_run.zones.loops:
            out.append({'protocol': prot.name, 'period_s': prot.wave.period_s,
                        'loop': lp.index, 'p_min_kpa': lp.p_min_kpa, 'p_max_kpa': lp.p_max_kpa,
                        'theta_min_deg': lp.theta_min_deg, 'theta_max_deg': lp.theta_max_deg,
                        'grad_ave_deg_per_kpa': lp.grad_ave_deg_per_kpa,
                        'top_width_kpa': lp.top_width_kpa,
                        'bottom_width_kpa': lp.bottom_width_kpa})
    return out


def write_csv(path: os.PathLike, table: Iterable[Mapping]) -> None:
    """Write the dead-zone rows to ``path``."""
    with open(path, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for row in table:
            writer.writerow({k: (f'{v:.6g}' if isinstance(v, float) else v)
                             for k, v in row.items()})


def write_trends_csv(path: os.PathLike, found: Iterable[hysteresis_trends.Trend]) -> None:
    """Write ``trend,holds,margin,unit`` per trend to ``path``."""
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(('trend', 'holds', 'margin', 'unit'))
        for t in found:
            writer.writerow((t.name, int(t.holds), f'{t.margin:.6g}', t.unit))


def deadzone_table(table: Iterable[Mapping]) -> str:
    """The dead-zone rows as a Markdown table (pressures kPa gauge, angles deg)."""
    lines = ['| protocol | cycle period (s) | loop | pressure (kPa) | angle (deg) '
             '| top dead-zone (kPa) | bottom dead-zone (kPa) |', '|---' * 7 + '|']
    for r in table:
        lines.append(f"| ({r['protocol']}) | {r['period_s']:g} | {r['loop']} "
                     f"| {r['p_min_kpa']:.1f} - {r['p_max_kpa']:.1f} "
                     f"| {r['theta_min_deg']:.1f} - {r['theta_max_deg']:.1f} "
                     f"| {r['top_width_kpa']:.1f} | {r['bottom_width_kpa']:.1f} |")
    return '\n'.join(lines) + '\n'


def trends_table(found: Iterable[hysteresis_trends.Trend]) -> str:
    """The trends as a Markdown table: name, holds or fails, margin with its unit."""
    lines = ['| trend of Sec. II-B | holds | margin |', '|---|---|---|']
    lines += [f"| `{t.name}` | {'yes' if t.holds else 'no'} | {t.margin_text()} |"
              for t in found]
    return '\n'.join(lines) + '\n'


def plot_loops(path: os.PathLike, protocol_run: ProtocolRun,
               slow_run: Optional[ProtocolRun] = None) -> None:
    """Angle against pressure of one protocol with its dead-zones highlighted, to PNG."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    if slow_run is not None:
        ax.plot(slow_run.record.p_kpa[:, 0], slow_run.record.theta_deg, color='0.75', lw=2.5,
                label=f'period {slow_run.protocol.wave.period_s:g} s')
    p, theta = protocol_run.record.p_kpa[:, 0], protocol_run.record.theta_deg
    ax.plot(p, theta, color='k', lw=0.8, label=f'period {protocol_run.protocol.wave.period_s:g} s')
    zone = protocol_run.zones.zone
    for value, color, label in ((1, 'tab:red', 'dead-zone, top (pressurise -> depressurise)'),
                                (-1, 'tab:blue', 'dead-zone, bottom (depressurise -> pressurise)')):
        sel = zone == value
        ax.plot(p[sel], theta[sel], '.', ms=2.0, color=color, label=label)
    ax.set_xlabel('pressure of PAM A [kPa gauge]')
    ax.set_ylabel('bending angle [deg]')
    ax.set_title(f'protocol ({protocol_run.protocol.name}): PAM B vented')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper left', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam characterize``."""
    parser.add_argument('--out', required=True, help='output directory (created if missing)')
    parser.add_argument('--period-s', type=float, default=60.0,
                        help='duration of one pressure cycle, s')
    parser.add_argument('--slow-factor', type=float, default=2.0,
                        help='the protocols run again with period * this factor (rate check)')
    parser.add_argument('--cycles', type=int, default=7, help='pressure cycles per protocol')
    parser.add_argument('--first-amplitude-kpa', type=float, default=420.0,
                        help='amplitude of the first cycle of both protocols, kPa')
    parser.add_argument('--decrement-kpa', type=float, default=60.0,
                        help='amplitude decrease per cycle, kPa')
    parser.add_argument('--seed', type=seed, default=0, help='plant seed (noise, variation)')
    add_plant_params_option(parser)
    add_doc_option(parser, DOC_BLOCK)


def run(args: argparse.Namespace) -> int:
    """Run (a) and (b) at two speeds, write deadzones.csv, the two loop plots and (with 7 or
    more loops) trends.csv."""
    if not (args.period_s > 0 and args.slow_factor > 0 and args.cycles >= 1):
        raise CommandError('need --period-s > 0, --slow-factor > 0, --cycles >= 1')
    if not 0 < args.first_amplitude_kpa <= PRESSURE_B_START_KPA:
        raise CommandError(f'--first-amplitude-kpa must lie in (0, '
                           f'{PRESSURE_B_START_KPA:g}] kPa')
    if args.first_amplitude_kpa - args.decrement_kpa * (args.cycles - 1) <= 20.0:
        raise CommandError('the last cycle needs an amplitude above 20 kPa '
                           '(fewer --cycles or a smaller --decrement-kpa)')
    check_block(args.doc, DOC_BLOCK)
    params = plant_params_from_args(args)
    out = check_output_dir(args.out)

    def work() -> int:
        kw = dict(cycles=args.cycles, first_amplitude_kpa=args.first_amplitude_kpa,
                  decrement_kpa=args.decrement_kpa)
        fast = protocols(args.period_s, **kw)
        slow = protocols(args.period_s * args.slow_factor, **kw)
        runs = run_protocols(fast + slow, params, seed=args.seed)
        table = rows(runs)
        print(f"{'prot':>4} {'period_s':>8} {'loop':>4} {'p_min':>7} {'p_max':>7} "
              f"{'th_min':>7} {'th_max':>7} {'top_kPa':>8} {'bottom_kPa':>10}")
        for r in table:
            print(f"{r['protocol']:>4} {r['period_s']:8.0f} {r['loop']:4d} {r['p_min_kpa']:7.1f} "
                  f"{r['p_max_kpa']:7.1f} {r['theta_min_deg']:7.1f} {r['theta_max_deg']:7.1f} "
                  f"{r['top_width_kpa']:8.1f} {r['bottom_width_kpa']:10.1f}")
        written, block = 'loops_a.png, loops_b.png', deadzone_table(table)
        try:
            found = hysteresis_trends.trends(runs[0], runs[1], runs[2])
        except ValueError as err:                    # too few loops: fewer --cycles
            print(f'trends of paper Sec. II-B: not checked ({err})')
            found = None
        else:
            print('trends of paper Sec. II-B (margin > 0: holds):')
            print(hysteresis_trends.describe(found))
            written += ', trends.csv'
            block += '\n' + trends_table(found)
        with staged_outputs(out) as stage:
            write_csv(stage / 'deadzones.csv', table)
            for i, name in enumerate(('a', 'b')):
                plot_loops(stage / f'loops_{name}.png', runs[i], runs[i + 2])
            if found is not None:
                write_trends_csv(stage / 'trends.csv', found)
        if found is None and (out / 'trends.csv').is_file():      # an earlier run's
            (out / 'trends.csv').unlink()
        print(f'wrote {out / "deadzones.csv"}, {written}')
        write_doc_block(args.doc, DOC_BLOCK, block)
        return 0

    return run_interruptible('dualpam characterize', work)
