"""``dualpam rig check``: read every channel of the rig and print volts and engineering units.

For the first day on the rig (doc/rig.md, "Sensor check"): it opens both boards, writes the
safe volts on the valves (and leaves them there), reads all AI channels ``--samples`` times,
software timed at the sample rate, and the angle source for as long, and prints one row per
channel: mean, min and max volts, and for the wired channels the calibrated pressure or angle
and whether it passes the trip checks.  Nothing is armed; the valves stay vented.
"""
import argparse
import statistics
import time
from typing import NamedTuple

from dualpam_drivers.daq.angle.from_config import angle_source
from dualpam_drivers.daq.angle.source import AngleSource
from dualpam_drivers.daq.contec import caio as aio
from dualpam_drivers.daq.rig_config import RigConfig, load_rig_file
from dualpam_drivers.errors import CommandError

__all__ = ['CheckRow', 'check_rig', 'format_rows']


class CheckRow(NamedTuple):
    """One channel: mean, min, max volts [V] (None for a digital angle), calibrated value."""

    channel: str
    signal: str
    v_mean: float | None
    v_min: float | None
    v_max: float | None
    value: str
    unit: str
    verdict: str


def check_rig(cfg: RigConfig, samples: int = 50, period_s: float = 0.002,
              angle: AngleSource | None = None) -> list:
    """Read the rig `samples` times, `period_s` [s] apart; one `CheckRow` per channel.

    Raises
    ------
    CommandError
        When a board or the angle source cannot be opened.
    """
    caio = aio.Caio(cfg.library)
    ao = caio.init(cfg.ao_device)
    ai = None
    angle = angle if angle is not None or cfg.angle_source == 'ai' else angle_source(cfg)
    try:
        caio.set_ao_range_all(ao, aio.RANGES[cfg.ao_range])
        n_ao = max(cfg.ao_channels) + 1
        safe = aio.float_array(n_ao)
        for ch, v in zip(cfg.ao_channels, cfg.safe_board_volts):
            safe[ch] = v
        caio.multi_ao(ao, safe)
        ai = caio.init(cfg.ai_device)
        n_ai = caio.max_channels(ai, output=False)
        caio.set_ai_range_all(ai, aio.RANGES[cfg.ai_range])
        caio.set_ai_channels(ai, n_ai)
        if angle is not None:
            angle.start()
        data = aio.float_array(n_ai)
        reads = [[] for _ in range(n_ai)]
        angles = []
        for _ in range(samples):
            caio.multi_ai(ai, data)
            for ch in range(n_ai):
                reads[ch].append(data[ch])
            if angle is not None and angle.latest() is not None:
                angles.append(angle.latest().raw)
            time.sleep(period_s)
    finally:
        if angle is not None:
            angle.stop()
        if ai is not None:
            caio.exit(ai)
        caio.exit(ao)
    return _rows(cfg, reads, angles, angle)


def _rows(cfg, reads, angles, angle):
    lo, hi = cfg.sensor_v_range
    named = {cfg.ai_channel_pressure_a: ('pressure A', cfg.pressure_calibration[0]),
             cfg.ai_channel_pressure_b: ('pressure B', cfg.pressure_calibration[1])}
    rows = []
    for ch, values in enumerate(reads):
        v_mean, v_min, v_max = statistics.fmean(values), min(values), max(values)
        value, unit, verdict, what = '', '', '', ''
        if ch in named:
            what, cal = named[ch]
            p = cal.value(v_mean)
            value, unit = f'{p:.1f}', 'kPa'
            verdict = 'ok' if lo <= v_min and v_max <= hi and p <= cfg.p_trip_kpa else \
                f'TRIP: outside {lo:.2f}-{hi:.2f} V or above {cfg.p_trip_kpa:g} kPa'
        elif cfg.angle_source == 'ai' and ch == cfg.ai_channel_angle:
            what, unit = 'angle', 'deg'
            a = cfg.angle_calibration.value(v_mean)
            value = f'{a:.2f}'
            verdict = 'ok' if cfg.angle_trip_min_deg <= a <= cfg.angle_trip_max_deg else 'TRIP'
        rows.append(CheckRow(f'AI{ch}', what, v_mean, v_min, v_max, value, unit, verdict))
    if angle is not None:
        if angles:
            a = cfg.angle_calibration.value(statistics.fmean(angles))
            ok = cfg.angle_trip_min_deg <= a <= cfg.angle_trip_max_deg
            rows.append(CheckRow(cfg.angle_source, 'angle', None, None, None, f'{a:.2f}', 'deg',
                                 'ok' if ok else 'TRIP'))
        else:
            errors = ', '.join(f'{k} {n}' for k, n in angle.errors.items()) or 'no reply'
            rows.append(CheckRow(cfg.angle_source, 'angle', None, None, None, '', 'deg',
                                 f'TRIP: no angle sample ({errors})'))
    return rows


def format_rows(rows: list) -> str:
    """The rows as a Markdown table."""
    lines = ['| channel | signal | V mean | V min | V max | value | unit | check |',
             '|---|---|---|---|---|---|---|---|']
    for ch, what, mean, v_min, v_max, value, unit, verdict in rows:
        volts = ['' if v is None else f'{v:.4f}' for v in (mean, v_min, v_max)]
        lines.append(f'| {ch} | {what} | ' + ' | '.join(volts)
                     + f' | {value} | {unit if value else ""} | {verdict} |')
    return '\n'.join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config FILE``, ``--samples N``."""
    parser.add_argument('--config', default='config/rig.yaml',
                        help='rig parameters (ROS params file; default: %(default)s)')
    parser.add_argument('--samples', type=int, default=250,
                        help='reads of every channel, 2 ms apart (default: %(default)s)')


def run(args: argparse.Namespace) -> int:
    """Check the rig; print the table; exit code 0 if every wired channel passes, else 1."""
    if args.samples < 1:
        raise CommandError(f'--samples must be >= 1, got {args.samples}')
    rows = check_rig(load_rig_file(args.config), args.samples)
    print(format_rows(rows))
    failed = [r for r in rows if r.verdict.startswith('TRIP')]
    print(f'\n{len(failed)} wired channel(s) would trip; the valves are at safe_v.' if failed
          else '\nevery wired channel in range; the valves are at safe_v.')
    return 1 if failed else 0
