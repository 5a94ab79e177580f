"""The suite's rule that a test starting a process carries ``slow`` (test/conftest.py) holds:
run against a throw-away suite with the same conftest, an unmarked test that starts a process
fails naming the rule, a marked one and an unmarked pure one pass."""
import pytest

from helpers import TESTS

pytest_plugins = ['pytester']

SUITE = '''
import multiprocessing
import subprocess
import sys

import pytest


def test_pure():
    assert sum(range(4)) == 6


def test_unmarked_subprocess():
    subprocess.run([sys.executable, '-c', 'pass'], check=True)


def test_unmarked_multiprocessing():
    proc = multiprocessing.get_context('spawn').Process(target=print)
    proc.start()
    proc.join()


@pytest.mark.slow
def test_marked_subprocess():
    subprocess.run([sys.executable, '-c', 'pass'], check=True)
'''


@pytest.mark.slow
def test_an_unmarked_test_that_starts_a_process_fails(pytester):
    pytester.makeconftest((TESTS / 'conftest.py').read_text())
    pytester.makeini('[pytest]\nmarkers =\n    slow: slow\n')
    pytester.makepyfile(test_suite=SUITE)
    result = pytester.runpytest_subprocess('-p', 'no:cacheprovider')
    result.assert_outcomes(passed=2, failed=2, errors=2)   # the call, and the check after it
    result.stdout.fnmatch_lines(['*test_unmarked_subprocess*starts a process (subprocess) but '
                                 'is not marked slow*'])
    assert 'test_unmarked_multiprocessing' in result.stdout.str()
