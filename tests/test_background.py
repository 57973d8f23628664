"""logtool.background: a forked child gives the serial result, its exception, or the serial
run when it dies; the console entry point leaves with the command's exit code.

The forking cases run in a fresh interpreter: this one may hold other threads by then (Dask's,
from the fleet tests), and in_background never forks beside a thread."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from logtool import background
from logtool.background import can_fork, in_background

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, 'PYTHONPATH': str(REPO), 'OPENBLAS_NUM_THREADS': '1'}
ENV.pop(background.JOBS_ENV, None)


def _fresh(code: str, prelude: str = '') -> dict:
    """Run prelude + code in a fresh interpreter (it prints one JSON line last); that JSON."""
    if sys.platform != 'linux' or len(os.sched_getaffinity(0)) < 2:
        pytest.skip('forks only on Linux with two usable CPUs')
    proc = subprocess.run([sys.executable, '-c', prelude + textwrap.dedent(code)],
                          capture_output=True, text=True, cwd=REPO, env=ENV, timeout=600,
                          check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


WORK = '''
import json, os
import numpy as np
from logtool.background import can_fork, in_background

def work(n):
    return {'pid': os.getpid(), 'x': np.random.default_rng(n).normal(size=1000).cumsum()}

def fails(msg):
    raise ValueError(msg)

def dies():
    os._exit(3)
'''


def test_a_forked_result_is_the_serial_one() -> None:
    got = _fresh(prelude=WORK, code='''
    a, b = in_background(work, 7).result(), work(7)
    print(json.dumps({'fork': can_fork(), 'child': a['pid'] != os.getpid(),
                      'same': bool((a['x'] == b['x']).all())}))
    ''')
    assert got == {'fork': True, 'child': True, 'same': True}


def test_the_childs_exception_is_raised_in_the_parent() -> None:
    """The function raised in the child: it runs again here and raises with its traceback."""
    got = _fresh(prelude=WORK, code='''
    try:
        in_background(fails, 'no rotor speed').result()
        said = None
    except ValueError as err:
        said = str(err)
    print(json.dumps({'said': said}))
    ''')
    assert got == {'said': 'no rotor speed'}


def test_a_child_that_dies_is_replaced_by_the_serial_run() -> None:
    got = _fresh(prelude=WORK, code='''
    pending = in_background(dies)
    pending._func = lambda: 5   # what this process runs when the child left no result
    print(json.dumps({'got': pending.result()}))
    ''')
    assert got == {'got': 5}


def test_a_flights_analysis_is_the_same_forked_and_serial() -> None:
    """The sample flight (identification, and within it the EKF, in children) against
    LOGTOOL_JOBS=1 (all in one process)."""
    got = _fresh('''
    import json, os
    from logtool.analysis import analyse
    from logtool.background import can_fork
    from logtool.io import open_log

    def run():
        return analyse(open_log('fixtures/sample.ulg'),
                       airframe='fixtures/airframes/fx450.toml').to_dict()

    forks = can_fork()
    forked = run()
    os.environ['LOGTOOL_JOBS'] = '1'
    serial = run()
    print(json.dumps({'fork': forks, 'same': forked == serial,
                      'identified': isinstance(forked['identification'], dict)
                      and 'error' not in forked['identification']}))
    ''')
    assert got == {'fork': True, 'same': True, 'identified': True}


def test_blas_on_several_threads_keeps_it_in_this_process(monkeypatch) -> None:
    for var in background.BLAS_ENV:
        monkeypatch.delenv(var, raising=False)
    assert not can_fork()
    assert in_background(os.getpid).result() == os.getpid()


def test_logtool_jobs_1_runs_it_in_this_process(monkeypatch) -> None:
    monkeypatch.setenv(background.JOBS_ENV, '1')
    assert not can_fork()
    assert in_background(os.getpid).result() == os.getpid()


def test_an_unasked_child_is_stopped_and_reaped() -> None:
    pending = in_background(os.getpid)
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
                          text=True, cwd=tmp_path, timeout=120, check=False, env=ENV)
    assert proc.returncode == code, proc.stderr
    if code == 0:
        assert proc.stdout.startswith('logtool ')
    else:
        assert 'Traceback' not in proc.stderr
