"""Target metric tables: what the twin should reproduce under a method, reference by reference.

A target CSV has the layout of the paper's tables as the project keeps them
(``test/data/paper_pid_baseline.csv``): a header with ``amplitude_deg``, ``period_s``,
``mae_deg``, ``rmse_deg``, ``e_max_deg`` and ``e_min_deg`` (``var_deg2`` may follow and is
shown, not fitted), one row per sinusoid of the protocol (centre 30 deg, 7 periods, central 5
scored; paper Sec. IV), errors in deg. The method (``pid``, ``pid_ff`` or ``pid_af``) comes from
a ``method`` column or, for a file without one, from ``--method``.

Where the targets hold a reference under both PID+FF and PID+AF, a fit also compares the
ratio of their RMSEs (`ratio_pairs`): PID+AF's gain over PID+FF is the paper's main result,
and a twin for tuning the law must reproduce it.  Its residual is ``(ours - target) /
RATIO_BAND``, so |r| <= 1 means within +-0.1 of the paper's ratio.
"""
import csv
import math
import os
from dataclasses import dataclass
from typing import Optional, Sequence

from dualpam_control.core.compensator import Method
from dualpam_drivers.errors import CommandError

__all__ = ['FITTED_METRICS', 'BANDS', 'RATIO_BAND', 'REQUIRED_COLUMNS', 'TargetRow',
           'ratio_pairs', 'read_targets', 'read_target_files']

#: The metrics a table fit compares, deg.
FITTED_METRICS = ('mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg')
#: Relative band of each fitted metric: a residual is (ours / target - 1) / band, so |r| <= 1
#: means within the band (the issue's calibration bands: +-25 % and +-35 %).
BANDS = {'mae_deg': 0.25, 'rmse_deg': 0.25, 'e_max_deg': 0.35, 'e_min_deg': 0.35}
#: Band of the PID+AF / PID+FF RMSE ratio, absolute (the ratio's residual is (ours -
#: target) / RATIO_BAND).
RATIO_BAND = 0.1
#: Columns a target table must have.
REQUIRED_COLUMNS = ('amplitude_deg', 'period_s') + FITTED_METRICS


@dataclass(frozen=True)
class TargetRow:
    """One reference of a target table: the sinusoid, the method, the metrics (deg)."""

    source: str
    amplitude_deg: float
    period_s: float
    method: Method
    metrics: dict

    @property
    def key(self) -> tuple:
        """(amplitude deg, period s, method): the run group that answers this row."""
        return (self.amplitude_deg, self.period_s, self.method)


def _method(value: str, where: str) -> Method:
    try:
        return Method(value.strip())
    except ValueError:
        raise CommandError(f"{where}: method '{value}' is not one of "
                           f"{', '.join(m.value for m in Method)}") from None


def read_targets(path: 'str | os.PathLike', method: Optional[str] = None) -> list[TargetRow]:
    """The rows of one target CSV; `method` for a file without a ``method`` column.

    Raises `CommandError` (one line naming the file) for a missing file or column, a method
    given twice or not at all, a malformed number or a repeated reference.
    """
    name = os.fspath(path)
    try:
        with open(path, newline='', encoding='utf-8') as f:
            reader = csv.DictReader(f)
            header = [h.strip() for h in (reader.fieldnames or [])]
            raw_rows = list(reader)
    except OSError as exc:
        raise CommandError(f'cannot read targets {name}: {exc.strerror}') from None
    except (csv.Error, UnicodeDecodeError) as exc:
        raise CommandError(f'{name}: not a CSV table ({exc})') from None
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise CommandError(f'{name}: missing column(s) {", ".join(missing)} (a target table '
                           f'needs {", ".join(REQUIRED_COLUMNS)})')
    has_column = 'method' in header
    if has_column and method is not None:
        raise CommandError(f'{name}: has a method column; give --method only for files '
                           'without one')
    if not has_column and method is None:
        raise CommandError(f'{name}: no method column; say which method it holds with --method')
    rows, seen = [], set()
    for line, raw in enumerate(raw_rows, start=2):
        raw = {k.strip(): v for k, v in raw.items() if k is not None}
        where = f'{name}:{line}'
        try:
            values = {c: float(raw[c]) for c in REQUIRED_COLUMNS}
        except (TypeError, ValueError):
            raise CommandError(f'{where}: malformed number in {", ".join(REQUIRED_COLUMNS)}') \
                from None
        if not all(math.isfinite(v) for v in values.values()):
            raise CommandError(f'{where}: numbers must be finite')
        if values['period_s'] <= 0 or values['amplitude_deg'] <= 0:
            raise CommandError(f'{where}: amplitude_deg and period_s must be > 0')
        if any(values[m] == 0 for m in FITTED_METRICS):
            raise CommandError(f'{where}: a target metric of 0 deg cannot be matched relatively')
        row = TargetRow(name, values['amplitude_deg'], values['period_s'],
                        _method(raw['method'], where) if has_column else _method(method, name),
                        {m: values[m] for m in FITTED_METRICS})
        if row.key in seen:
            raise CommandError(f'{where}: reference {row.amplitude_deg:g} deg, '
                               f'{row.period_s:g} s, {row.method.value} appears twice')
        seen.add(row.key)
        rows.append(row)
    if not rows:
        raise CommandError(f'{name}: no target rows')
    return rows


def read_target_files(paths: Sequence['str | os.PathLike'],
                      methods: Optional[Sequence[str]] = None) -> list[TargetRow]:
    """The rows of several target files; `methods`: one for all files or one per file."""
    methods = list(methods or [])
    if len(methods) not in (0, 1, len(paths)):
        raise CommandError(f'--method takes one method or one per --targets file '
                           f'({len(paths)}), got {len(methods)}')
    per_file = methods * len(paths) if len(methods) == 1 else methods or [None] * len(paths)
    rows, seen = [], {}
    for path, method in zip(paths, per_file):
        for row in read_targets(path, method):
            if row.key in seen:
                raise CommandError(f'{row.source}: reference {row.amplitude_deg:g} deg, '
                                   f'{row.period_s:g} s, {row.method.value} is also in '
                                   f'{seen[row.key]}')
            seen[row.key] = row.source
            rows.append(row)
    return rows


def ratio_pairs(targets: Sequence[TargetRow]) -> list[tuple[int, int]]:
    """``(i_ff, i_af)``: the indices in `targets` of the PID+FF and the PID+AF row of every
    reference that both methods' tables name, in the PID+AF rows' order."""
    ff = {(t.amplitude_deg, t.period_s): i for i, t in enumerate(targets)
          if t.method is Method.PID_FF}
    return [(ff[(t.amplitude_deg, t.period_s)], i) for i, t in enumerate(targets)
            if t.method is Method.PID_AF and (t.amplitude_deg, t.period_s) in ff]
