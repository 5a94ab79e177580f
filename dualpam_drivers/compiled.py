"""Per-sample laws compiled with numba, with a fall-back when the JIT cache cannot be written.

Every per-sample law of the package (the compensator, the pressure loop, the plant step, the
AO/AI scaling) is one plain scalar Python function decorated with `compiled` (or `ufunc` for
the element-wise scaling). numba compiles it to machine code on its first call and keeps the
code in a cache on disk (below), so later processes load it in milliseconds.  Where no cache
can be written (no writable home or ``NUMBA_CACHE_DIR``), the laws are compiled for this
process only: a warning says so once, and everything keeps working.

The same function runs uncompiled as ``law.py_func`` (what the tests use to check that the
compiled and the Python arithmetic agree), and ``NUMBA_DISABLE_JIT=1`` runs the whole package
uncompiled (slow; for stepping through a law in a debugger).

numba keys a function's cache on its own source file only, so a compiled law that calls
(inlines) a law of another file would keep the old code of that one after an edit.  The cache
therefore lives in a directory named after a digest of every source file of the package:
``$NUMBA_CACHE_DIR/dualpam-<digest>``, by default ``~/.cache/dualpam/numba-<digest>``.  Any
change to the package starts a fresh cache; old ones can be deleted at any time.
"""
import hashlib
import os
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import numba

__all__ = ['compiled', 'ufunc']

_warned = []
_PACKAGE_ROOT = Path(__file__).resolve().parent.parent
_SOURCES = ('dualpam_drivers', 'dualpam_control', 'dualpam_sim')


def _digest() -> str:
    """A digest of every Python source of the package (16 hex)."""
    h = hashlib.sha256()
    for part in _SOURCES:
        for path in sorted((_PACKAGE_ROOT / part).rglob('*.py')):
            h.update(str(path.relative_to(_PACKAGE_ROOT)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _cache_dir() -> str | None:
    """This source's cache directory, created; None where it cannot be written."""
    base = os.environ.get('NUMBA_CACHE_DIR')
    if base:
        path = Path(base) / f'dualpam-{_digest()}'
    else:
        path = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache') / 'dualpam' / (
            f'numba-{_digest()}')
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError as exc:
        _say_once('the package', f'{path}: {exc.strerror}')
        return None
    return str(path)


def _say_once(name: str, reason: str) -> None:
    if not _warned:
        _warned.append(name)
        warnings.warn(f'dualpam: the JIT cache cannot be written ({reason}); the per-sample laws '
                      f'(first: {name}) are compiled for this process only, which makes its '
                      f'start slower', RuntimeWarning, stacklevel=3)


def compiled(fn: Callable | None = None, *, parallel: bool = False) -> Callable:
    """`fn` compiled in nopython mode (``numba.njit``, inlined into compiled callers), cached
    on disk where it can be.  IEEE arithmetic as numpy's (``error_model='numpy'``: x / 0 is
    inf or NaN, never an exception).  ``@compiled(parallel=True)`` runs the ``numba.prange``
    loops of `fn` on all cores (the batch loops over independent runs)."""
    if fn is None:
        return lambda f: compiled(f, parallel=parallel)
    options = dict(error_model='numpy', parallel=parallel)
    if not parallel:
        options['inline'] = 'always'
    try:
        return numba.njit(cache=_CACHE is not None, **options)(fn)
    except RuntimeError as exc:          # numba: "cannot cache function ...: no locator"
        _say_once(fn.__qualname__, str(exc))
        return numba.njit(**options)(fn)


def ufunc(signatures: list[str]) -> Callable[[Callable], Callable]:
    """A decorator: a scalar function as a numpy ufunc of `signatures` (``numba.vectorize``),
    callable on arrays from Python and on scalars from `compiled` code; cached where it can be."""
    def decorate(fn: Callable) -> Callable:
        try:
            return numba.vectorize(signatures, cache=_CACHE is not None)(fn)
        except RuntimeError as exc:
            _say_once(fn.__qualname__, str(exc))
            return numba.vectorize(signatures)(fn)
    return decorate


_CACHE = _cache_dir()
if _CACHE is not None:
    numba.config.CACHE_DIR = _CACHE      # numba's own locator then writes there
