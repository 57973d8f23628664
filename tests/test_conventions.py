"""Tests that keep the architecture's conventions true (layering, registry, mappings)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

from logtool.io import READERS
from logtool.io.mapping import builtin_mapping
from logtool.model import CHANNELS
from tests.conftest import REPO

STDLIB = set(sys.stdlib_module_names) | {'__future__'}


def imports(path: Path) -> set[str]:
    """Top-level module names (or logtool.x.y paths) imported by one file."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


def package_imports(folder: str) -> set[str]:
    return set().union(*(imports(p) for p in (REPO / folder).rglob('*.py')))


def _third_party(names: set[str]) -> set[str]:
    return {n for n in names if n.split('.')[0] not in STDLIB}


def test_model_depends_only_on_numpy_pandas_and_itself() -> None:
    allowed = ('numpy', 'pandas', 'logtool._lazy', 'logtool._typing', 'logtool.errors',
               'logtool.model')  # the _ modules are stdlib-only base utilities
    bad = {n for n in _third_party(package_imports('logtool/model')) if not n.startswith(allowed)}
    assert not bad


def test_control_is_pure_numerics() -> None:
    if not (REPO / 'logtool/control').is_dir():
        pytest.skip('no control package yet')
    names = package_imports('logtool/control')
    assert not {n for n in names if n.startswith(('pandas', 'logtool.model', 'logtool.io'))}


def test_nothing_imports_the_cli() -> None:
    for path in REPO.glob('*/**/*.py'):
        # tests and bench/ drive the CLI as users do, and logtool/__main__.py is its entry
        # point (python -m logtool); the library itself never imports it
        if 'cli' in path.parts or path.parts[len(REPO.parts)] in {'tests', 'bench', '.venv',
                                                                   '.ci-venv'}:
            continue
        if path == REPO / 'logtool' / '__main__.py':
            continue
        assert not {n for n in imports(path) if n.startswith('logtool.cli')}, path


def test_readers_sniff_and_have_formats() -> None:
    for fmt, reader in READERS.items():
        assert reader.format is fmt
        assert reader.sniff(Path('x.unknown'), b'\x00' * 64) is False, fmt


def test_builtin_mappings_name_known_channels_only() -> None:
    for path in (REPO / 'logtool/io/mappings').glob('*.toml'):
        mapping = builtin_mapping(path.stem)
        assert set(mapping) <= set(CHANNELS), path.name
