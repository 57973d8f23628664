"""logtool.background: a forked child gives the serial result, its exception, or the serial
run when it dies; the console entry point leaves with the command's exit code."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from logtool import background
from logtool.background import can_fork, in_background

REPO = Path(__file__).resolve().parents[1]
forks = pytest.mark.skipif(not can_fork(), reason='this process may not fork a child here')


def _work(n: int) -> dict[str, object]:
    rng = np.random.default_rng(n)
    return {'pid': os.getpid(), 'x': rng.normal(size=1000).cumsum(), 'n': n}


def _fails(msg: str) -> None:
    raise ValueError(msg)


def _dies() -> int:
    os._exit(3)


@forks
def test_a_forked_result_is_the_serial_one() -> None:
    got = in_background(_work, 7).result()
    want = _work(7)
    assert got['pid'] != os.getpid()   # it ran in a child
    np.testing.assert_array_equal(got['x'], want['x'])
    assert got['n'] == 7


@forks
def test_the_childs_exception_is_raised_in_the_parent() -> None:
    pending = in_background(_fails, 'no rotor speed')
    with pytest.raises(ValueError, match='no rotor speed'):
        pending.result()


@forks
def test_a_child_that_dies_is_replaced_by_the_serial_run() -> None:
    calls = []

    def dies_in_child() -> int:
        if calls == []:
            calls.append('parent')
        return 5

    pending = in_background(_dies)
    pending._func = dies_in_child   # what the parent runs when the child left no result
    assert pending.result() == 5
    assert calls == ['parent']


@forks
def test_a_flights_analysis_is_the_same_forked_and_serial(monkeypatch) -> None:
    """The sample flight (identification in a child) against LOGTOOL_JOBS=1 (all here)."""
    from logtool.analysis import analyse
    from logtool.io import open_log

    sample = REPO / 'fixtures' / 'sample.ulg'
    airframe = REPO / 'fixtures' / 'airframes' / 'fx450.toml'
    forked = analyse(open_log(sample), airframe=airframe).to_dict()
    monkeypatch.setenv(background.JOBS_ENV, '1')
    serial = analyse(open_log(sample), airframe=airframe).to_dict()
    assert forked['identification'] is not None
    assert forked == serial


def test_logtool_jobs_1_runs_it_in_this_process(monkeypatch) -> None:
    monkeypatch.setenv(background.JOBS_ENV, '1')
    assert not can_fork()
    assert in_background(_work, 3).result()['pid'] == os.getpid()


def test_an_unasked_child_is_stopped_and_reaped() -> None:
    pending = in_background(_work, 1)
    pid = pending._pid
    del pending
    if pid is not None:
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)


@pytest.mark.parametrize(('args', 'code'), [(['--version'], 0), (['info', 'missing.ulg'], 2),
                                            (['no-such-command'], 2)])
def test_the_console_entry_exits_with_the_commands_code(args: list[str], code: int,
                                                        tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, '-m', 'logtool', *args], capture_output=True,
                          text=True, cwd=tmp_path, timeout=120, check=False,
                          env={**os.environ, 'PYTHONPATH': str(REPO)})
    assert proc.returncode == code, proc.stderr
    if code == 0:
        assert proc.stdout.startswith('logtool ')
    else:
        assert 'Traceback' not in proc.stderr
