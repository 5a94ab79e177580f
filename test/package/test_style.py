"""Code style as one rule set for everyone: ruff (ruff.toml) and the public APIs' ``__all__``."""
import ast
import subprocess
import sys

import pytest

from helpers import ROOT

SOURCES = ['dualpam_drivers', 'dualpam_control', 'dualpam_sim', 'test', 'launch', 'setup.py']


@pytest.mark.slow
def test_ruff_finds_nothing():
    """Absolute, sorted imports; no unused names or imports; no undefined names."""
    out = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--no-cache', *SOURCES],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def _module_names(tree):
    """Public names a module defines at top level (functions, classes, constants)."""
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split('.')[0] for a in node.names)
    return names


def _declared_all(tree):
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', '') == '__all__'
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    return None


def test_every_module_with_a_public_api_declares_it():
    """Each module that defines public functions or classes lists them in ``__all__``, and
    every name it lists exists."""
    missing, unknown = [], []
    for package in SOURCES[:3]:
        for path in sorted((ROOT / package).rglob('*.py')):
            tree = ast.parse(path.read_text(encoding='utf-8'))
            public = {n.name for n in tree.body
                      if isinstance(n, (ast.FunctionDef, ast.ClassDef))
                      and not n.name.startswith('_') and n.name not in ('main', 'run',
                                                                         'add_arguments')}
            declared = _declared_all(tree)
            rel = path.relative_to(ROOT)
            if declared is None:
                if public:
                    missing.append(f'{rel}: {sorted(public)}')
                continue
            unknown += [f'{rel}: {name}' for name in declared
                        if name not in _module_names(tree)]
    assert not missing, 'no __all__:\n' + '\n'.join(missing)
    assert not unknown, '__all__ names what the module does not define:\n' + '\n'.join(unknown)
