"""`check_number`, the scalar validator of the core's parameter objects."""
import math
from fractions import Fraction

import numpy as np
import pytest

from dualpam_control.core.checks import check_number


@pytest.mark.parametrize('value, expected', [(3, 3.0), (2.5, 2.5), (np.float32(0.5), 0.5),
                                             (Fraction(1, 4), 0.25), (-7.0, -7.0)])
def test_returns_real_numbers_as_float(value, expected):
    out = check_number('Owner', 'x', value)
    assert type(out) is float and out == expected


@pytest.mark.parametrize('value', [True, False, '1.0', None, [1.0], 1 + 0j])
def test_refuses_what_is_not_a_real_number(value):
    with pytest.raises(ValueError, match=r'^Owner\.x \[kPa\] must be a real number'):
        check_number('Owner', 'x', value, 'kPa')


def test_refuses_nan_always_and_inf_unless_allowed():
    for value in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match=r'^Owner\.x must be finite'):
            check_number('Owner', 'x', value)
    with pytest.raises(ValueError, match='must be finite'):
        check_number('Owner', 'x', math.nan, allow_inf=True)
    assert check_number('Owner', 'x', -math.inf, allow_inf=True) == -math.inf


def test_minimum_is_inclusive_and_above_exclusive():
    assert check_number('Owner', 'x', 0.0, minimum=0.0) == 0.0
    with pytest.raises(ValueError, match=r'^Owner\.x \[s\] must be >= 0\.0, got -1e-09'):
        check_number('Owner', 'x', -1e-9, 's', minimum=0.0)
    assert check_number('Owner', 'x', 1e-12, above=0.0) == 1e-12
    with pytest.raises(ValueError, match=r'^Owner\.x \[s\] must be > 0\.0, got 0\.0'):
        check_number('Owner', 'x', 0.0, 's', above=0.0)
