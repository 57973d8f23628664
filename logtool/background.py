"""Run one function beside the caller's work, in a forked process, where that is safe.

`analyse` identifies the airframe (the longest stage) while it computes the stages that do not
need the identified model. On Linux with more than one usable CPU, BLAS on one thread and no
other thread running, the function runs in a child process forked from this one: it sees the
same objects without copying them, and its result comes back pickled through a pipe. Anywhere
else (one CPU, macOS, Windows, BLAS on several threads, a process with threads,
LOGTOOL_JOBS=1) it runs in this process when its result is asked for, so the result is the
same either way; a child that raises, or dies, without a result is replaced by that serial
run (which raises the exception here, with its traceback).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar('T')

JOBS_ENV = 'LOGTOOL_JOBS'   # '1': never fork
BLAS_ENV = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


class Pending(Generic[T]):
    """A result being computed (`result()` waits for it, once)."""

    def __init__(self, func: Callable[..., T], args: tuple, pid: int | None = None,
                 fd: int | None = None) -> None:
        self._func, self._args, self._pid, self._fd = func, args, pid, fd

    def result(self) -> T:
        """The function's return value. Where the child raised (or its result would not
        pickle, or it died), the function runs here: its exception, with its traceback, is
        raised in this process."""
        if self._pid is None:
            return self._func(*self._args)
        with os.fdopen(self._fd, 'rb') as pipe:
            data = pipe.read()
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        if not data or os.waitstatus_to_exitcode(status) != 0:
            # the child raised, could not send its whole result or died: run it here
            return self._func(*self._args)
        return pickle.loads(data)

    def __del__(self) -> None:
        if self._pid is not None:   # never asked for: stop the child, reap it
            with contextlib.suppress(OSError):   # already gone
                os.kill(self._pid, signal.SIGKILL)
                os.waitpid(self._pid, 0)
                os.close(self._fd)


def can_fork() -> bool:
    """True where a forked child may run beside this process: Linux, at least two usable
    CPUs, BLAS on one thread (OPENBLAS_NUM_THREADS, OMP_NUM_THREADS or MKL_NUM_THREADS set to
    1 before numpy loads, as the console script does: OpenBLAS's threads spin between calls,
    and two processes' threads on two CPUs made the identification tests 10-50 % slower than
    one process), only the main thread running (a lock held by another thread would stay
    held in the child) and LOGTOOL_JOBS not set to 1."""
    if sys.platform != 'linux' or os.environ.get(JOBS_ENV, '').strip() == '1':
        return False
    if not any(os.environ.get(var, '').strip() == '1' for var in BLAS_ENV):
        return False
    if len(os.sched_getaffinity(0)) < 2:
        return False
    return threading.active_count() == 1


def in_background(func: Callable[..., T], *args: object) -> Pending[T]:
    """Start func(*args) in a forked child where can_fork(); else defer it to result()."""
    if not can_fork():
        return Pending(func, args)
    for stream in (sys.stdout, sys.stderr):   # nothing buffered is written twice
        stream.flush()
    try:
        read, write = os.pipe()
    except OSError:
        return Pending(func, args)
    try:
        pid = os.fork()
    except OSError:   # no memory or process slot for a child
        os.close(read)
        os.close(write)
        return Pending(func, args)
    if pid == 0:   # the child: compute, send, leave without the parent's teardown
        code = 1
        try:
            os.close(read)
            payload = pickle.dumps(func(*args), protocol=pickle.HIGHEST_PROTOCOL)
            with os.fdopen(write, 'wb') as pipe:
                pipe.write(payload)
            for stream in (sys.stdout, sys.stderr):
                stream.flush()
            code = 0
        finally:   # without data (it raised, or the result did not pickle) the parent
            os._exit(code)   # runs the function itself and raises there
    os.close(write)
    return Pending(func, args, pid, read)
