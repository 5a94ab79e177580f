"""The JIT cache of the compiled laws: where it goes, and a process that cannot write one.

Each case runs a fresh interpreter (the cache directory is chosen at import), so these are
process tests.
"""
import os
import subprocess
import sys

import pytest

from dualpam_control.core.compensator import OUT_P_A, Compensator

FIRST_ANSWER = ('from dualpam_control.core.compensator import Compensator, OUT_P_A; '
                'print(repr(float(Compensator().update_one(0.0, 30.0, 29.0)[OUT_P_A])))')


def _run(env_changes):
    env = {**os.environ, **env_changes}
    return subprocess.run([sys.executable, '-W', 'default', '-c', FIRST_ANSWER], env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_an_unwritable_cache_is_said_once_and_the_law_still_runs():
    done = _run({'NUMBA_CACHE_DIR': '/dev/null/cache'})     # cannot be made, even by root
    assert done.returncode == 0, done.stderr
    warnings = [line for line in done.stderr.splitlines() if 'cannot be written' in line]
    assert len(warnings) == 1, done.stderr
    assert '/dev/null/cache/dualpam-' in warnings[0]
    expected = float(Compensator().update_one(0.0, 30.0, 29.0)[OUT_P_A])
    assert float(done.stdout) == expected


@pytest.mark.slow
def test_the_cache_is_kept_per_source_digest(tmp_path):
    done = _run({'NUMBA_CACHE_DIR': str(tmp_path)})
    assert done.returncode == 0, done.stderr
    assert 'cannot be written' not in done.stderr
    (cache,) = tmp_path.iterdir()
    assert cache.name.startswith('dualpam-') and len(cache.name) == len('dualpam-') + 16
    assert any(p.suffix == '.nbi' for p in cache.rglob('*'))   # numba's index files
