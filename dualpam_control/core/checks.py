"""Validation shared by the core: scalar parameter fields, and a batch's per-sample inputs.

Every parameter dataclass of `dualpam_control.core` checks its fields in ``__post_init__``
with `check_number`, so a bad value fails at construction with one `ValueError` that names the
owner, the field and its unit.  The stateful batch classes take their inputs through
`batch_columns`.
"""
import math
import numbers

import numpy as np

__all__ = ['batch_columns', 'check_number']


def batch_columns(owner: str, shape: tuple[int, ...], *values) -> list[np.ndarray]:
    """Each of `values` (scalars or arrays) broadcast to the batch `shape`, as a fresh flat
    float array (what the compiled batch loops take); ValueError naming `owner` when one does
    not broadcast."""
    n = int(np.prod(shape, dtype=int))
    columns = []
    for value in values:
        column = np.empty(n)
        try:
            column.reshape(shape)[...] = value
        except ValueError:
            raise ValueError(f'{owner}: inputs of shape {np.shape(value)} do not broadcast to '
                             f'the batch shape {shape}') from None
        columns.append(column)
    return columns


def check_number(owner: str, name: str, value: object, unit: str = '', *,
                 minimum: float | None = None, above: float | None = None,
                 allow_inf: bool = False) -> float:
    """Validate one value-object field; raise ValueError naming field and unit.

    Parameters
    ----------
    owner : str
        Name of the class (or function) the field belongs to, for the message.
    name : str
        Field name, for the message.
    value : object
        The value to check: a real number (``bool`` is refused).
    unit : str, optional
        Unit of the field, shown in brackets in the message (``''``: none shown).
    minimum : float, optional
        Inclusive lower bound, in the field's unit.
    above : float, optional
        Exclusive lower bound, in the field's unit.
    allow_inf : bool, optional
        Accept +-inf (NaN is always refused).

    Returns
    -------
    float
        `value` as a float, in the field's unit.

    Raises
    ------
    ValueError
        If `value` is not a real number, not finite (unless `allow_inf`), or out of bounds.
    """
    where = f'{owner}.{name}' + (f' [{unit}]' if unit else '')
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise ValueError(f'{where} must be a real number, got {value!r}')
    value = float(value)
    if math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise ValueError(f'{where} must be finite, got {value!r}')
    if minimum is not None and value < minimum:
        raise ValueError(f'{where} must be >= {minimum}, got {value!r}')
    if above is not None and not value > above:
        raise ValueError(f'{where} must be > {above}, got {value!r}')
    return value
