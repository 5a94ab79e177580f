"""Markdown for the benchmarks' results: what ``dualpam bench ... --doc PAGE`` writes.

Each benchmark renders its figures with `markdown_table` and opens them with
`measured_line`, which says how and where they were measured (timings depend on the machine
and on what else runs on it).
"""
import datetime
import os
from collections.abc import Iterable, Sequence

__all__ = ['markdown_table', 'measured_line']


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """A Markdown table; cells are written with ``str``."""
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(str(cell) for cell in row) + ' |' for row in rows]
    return '\n'.join(lines)


def measured_line(command: str, load_before: float) -> str:
    """One sentence: the command, the date (UTC), the cores, the load average before and now.

    Parameters
    ----------
    command : str
        The command line that measured, e.g. ``'dualpam bench protocol --repeats 5'``.
    load_before : float
        1-minute load average when the measurement started.
    """
    today = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    return (f'Measured by `{command}` on {today} on {os.cpu_count()} cores, load average '
            f'{load_before:.2f} before and {os.getloadavg()[0]:.2f} after.')
