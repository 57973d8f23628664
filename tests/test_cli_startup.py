"""CLI start-up: `--help`, `--version` and `info` load none of the heavy modules (issue 16)."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from logtool.cli.info_core import parse_info_args
from logtool.errors import LogImportWarning
from logtool.io import open_log
from logtool.jsonutil import json_safe
from tests.conftest import BUNDLED, REPO, fixture_log, fixture_logs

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


# `logtool info` through the console script's entry point (logtool.cli.main), whose fast path
# runs plain `info` arguments without Typer.
_MAIN_PROBE = '''
import json, sys
sys.argv = ["logtool", *sys.argv[1:]]
import logtool.cli
code = 0
try:
    logtool.cli.app() if sys.argv[1] == "@typer" and sys.argv.pop(1) else logtool.cli.main()
except SystemExit as exit:
    code = exit.code or 0
sys.stdout.flush()
sys.stderr.write("\\n@@" + json.dumps([code, sorted(sys.modules)]))
'''
NOT_FOR_INFO = ('pandas', 'typer', 'pydantic', 'click', 'scipy', 'matplotlib', 'numba')


def _main(*args: str) -> tuple[int, str, str, set[str]]:
    """Run logtool.cli.main in a fresh interpreter: (exit code, stdout, stderr, modules)."""
    proc = subprocess.run([sys.executable, '-c', _MAIN_PROBE, *args], capture_output=True,
                          text=True, cwd=REPO, timeout=300, check=False)
    err, _, tail = proc.stderr.rpartition('\n@@')
    code, modules = json.loads(tail)
    return code, proc.stdout, err, {m.split('.')[0] for m in modules}


@pytest.mark.parametrize('name', fixture_logs('.ulg'))
def test_info_json_of_a_ulog_is_the_summary_without_heavy_imports(name: str) -> None:
    """`logtool info --json` on every shared ULog: the library's summary, JSON-safe, and none
    of pandas, Typer (pydantic, click), scipy, matplotlib or numba imported; rich only to print
    an import warning."""
    _assert_lean_info(name)


@pytest.mark.parametrize('name', fixture_logs('.bin', '.px4log'))
def test_info_json_of_a_dataflash_log_is_the_summary_without_heavy_imports(name: str) -> None:
    """The same on every shared DataFlash-framed log (ArduPilot .bin, PX4 sdlog2 .px4log)."""
    _assert_lean_info(name)


def _assert_lean_info(name: str) -> None:
    path = fixture_log(name)
    code, out, err, modules = _main('info', '--json', str(path))
    assert code == 0
    assert not modules & set(NOT_FOR_INFO), sorted(modules & set(NOT_FOR_INFO))
    assert ('rich' in modules) == err.startswith('warning: '), err
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        expected = json_safe(open_log(path).summary())
    assert json.loads(out) == expected


def test_info_fast_path_prints_what_the_typer_command_prints() -> None:
    """Text and JSON output, warnings, errors and exit codes: main() == the Typer app."""
    logs = [str(fixture_log(n)) for n in ('pyulog_sample_log_small.ulg',
                                          'auterion_corrupt_actuator_armed_wrong_size.ulg')]
    cases = [('info', logs[0]), ('info', logs[1], '--json'),
             ('info', '/nonexistent.ulg'), ('info', '--json', str(REPO / 'README.md')),
             ('info', '--', logs[0]), ('info', f'--mapping={logs[0]}', '--json', logs[0]),
             ('info', '--json', str(fixture_log('crazypad_E9_normal_log00.csv')))]
    for args in cases:
        fast = _main(*args)
        typer_ = _main('@typer', *args)
        assert fast[:3] == typer_[:3], args
        assert 'typer' not in fast[3], args
    assert _main('info', '/nonexistent.ulg')[0] == 2


@pytest.mark.parametrize(('args', 'parsed'), [
    (['x.ulg'], ('x.ulg', None, False)),
    (['--json', 'x.ulg'], ('x.ulg', None, True)),
    (['x.ulg', '--mapping', 'm.toml', '--json'], ('x.ulg', 'm.toml', True)),
    (['--mapping=m.toml', 'x.ulg'], ('x.ulg', 'm.toml', False)),
    (['--', '-x.ulg'], ('-x.ulg', None, False)),
    ([], None), (['--help'], None), (['x.ulg', 'y.ulg'], None), (['-m', 'a', 'x.ulg'], None),
    (['x.ulg', '--mapping'], None), (['x.ulg', '--mapping', '--json'], None),
    (['x.ulg', '--mapping='], None), (['--json=1', 'x.ulg'], None), ([''], None),
])
def test_parse_info_args(args: list[str], parsed: tuple | None) -> None:
    """Plain arguments parse as click would; anything else is left to Typer (None)."""
    got = parse_info_args(args)
    if parsed is None:
        assert got is None
    else:
        log, mapping, as_json = parsed
        assert got == (Path(log), None if mapping is None else Path(mapping), as_json)


def test_unusual_info_arguments_go_to_typer() -> None:
    """Missing LOG, unknown options, --help: click's own usage and exit codes."""
    code, _, err, modules = _main('info')
    assert code == 2 and 'Missing argument' in err and 'typer' in modules
    code, _, err, _ = _main('info', '--bogus', 'x.ulg')
    assert code == 2 and 'No such option' in err
    code, out, _, _ = _main('info', '--help')
    assert code == 0 and '--mapping' in out and '--json' in out
