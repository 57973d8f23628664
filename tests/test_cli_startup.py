"""CLI start-up: `--help`, `--version` and `info` load none of the heavy modules (issue 16)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import BUNDLED, REPO

HEAVY = ('matplotlib', 'scipy.optimize', 'scipy.signal', 'filterpy', 'numba', 'reports',
         'identification')

_PROBE = '''
import json, sys
from logtool.cli import app
try:
    app(sys.argv[1:])
except SystemExit:
    pass
print("\\n@@" + json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in {roots})))
'''


def _loaded(*args: str) -> tuple[set[str], str]:
    """Run the CLI in a fresh interpreter; return the loaded modules and its output."""
    roots = sorted({m.split('.')[0] for m in HEAVY})
    probe = _PROBE.replace('{roots}', repr(set(roots)))
    proc = subprocess.run([sys.executable, '-c', probe, *args], capture_output=True, text=True,
                          cwd=REPO, timeout=300, check=False)
    out, _, mods = proc.stdout.rpartition('\n@@')
    return set(json.loads(mods)), out


def _heavy(loaded: set[str]) -> list[str]:
    return [m for m in HEAVY if m in loaded]


def test_help_imports_nothing_heavy() -> None:
    loaded, out = _loaded('--help')
    assert 'Commands:' in out and 'info' in out and 'identify' in out
    assert not _heavy(loaded)
    assert not loaded & {'scipy', 'numpy'}


@pytest.mark.parametrize('command', ['info', 'identify', 'report', 'simulate', 'replay'])
def test_command_help_imports_only_that_command(command: str) -> None:
    loaded, out = _loaded(command, '--help')
    assert 'Usage:' in out
    if command == 'info':
        assert not _heavy(loaded)


def test_version() -> None:
    loaded, out = _loaded('--version')
    assert out.startswith('logtool ')
    assert not _heavy(loaded)


def test_export_imports_nothing_heavy(tmp_path) -> None:
    log = BUNDLED / 'sample.ulg'
    if not log.exists():
        pytest.skip('bundled sample.ulg missing')
    loaded, out = _loaded('export', '-o', str(tmp_path / 'x.parquet'), str(log))
    assert (tmp_path / 'x.parquet').exists(), out
    assert not _heavy(loaded), _heavy(loaded)


def test_python_m_logtool_cli() -> None:
    proc = subprocess.run([sys.executable, '-m', 'logtool.cli', '--version'], capture_output=True,
                          text=True, cwd=REPO, timeout=300, check=False)
    assert proc.returncode == 0 and proc.stdout.startswith('logtool ')


def test_info_imports_nothing_heavy() -> None:
    log = BUNDLED / 'sample.ulg'
    if not log.exists():
        pytest.skip('bundled sample.ulg missing')
    loaded, out = _loaded('info', '--json', str(log))
    assert json.loads(out)['format'] == 'ulog'
    assert not _heavy(loaded), _heavy(loaded)
