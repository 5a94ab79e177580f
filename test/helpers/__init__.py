"""What the suite's tests share: where things are.

``ROOT`` the source tree, ``DATA`` the tests' data (``test/data``), ``TESTS`` the suite,
``HELPERS`` this package (scripts that tests run by path), ``BIN`` the venv's executables (the
installed ``dualpam`` and node executables that process tests start).
"""
import sys
from pathlib import Path

__all__ = ['BIN', 'DATA', 'HELPERS', 'ROOT', 'TESTS']

HELPERS = Path(__file__).resolve().parent
TESTS = HELPERS.parent
ROOT = TESTS.parent
DATA = TESTS / 'data'
BIN = Path(sys.executable).parent
