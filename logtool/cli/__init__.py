"""The `logtool` command line: a thin Typer layer over the library.

Start-up is paid by every command, so importing this package imports nothing else: the Typer
app (logtool.cli._app, `app` here) is built on first use, and `main` runs `logtool info` on
plain arguments without Typer at all (logtool.cli.info_core.fast_info). `logtool --help` lists
the commands from their modules' docstrings (read with `ast`, not imported), and only the
command that runs is imported (with its numpy/scipy/matplotlib needs).
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Final

from logtool._lazy import lazy_getattr

if TYPE_CHECKING:
    from logtool.cli._app import LazyGroup, app

__all__ = ['COMMANDS', 'LazyGroup', 'app', 'entry', 'main']

# Commands: ONE LINE PER COMMAND, 'name': 'module:function'. The function is a normal Typer
# command (options as Annotated parameters, help from its docstring) in its own module of
# logtool/cli/; that module is imported only when the command runs or its own --help is asked.
# Keep heavy imports (scipy, matplotlib, numba kernels, reports) inside functions or in modules
# only that command imports.
COMMANDS: Final[dict[str, str]] = {
    'identify': 'logtool.cli.identify:identify',
    'replay': 'logtool.cli.replay:replay',
    'info': 'logtool.cli.inspect:info',
    'export': 'logtool.cli.inspect:export',
    'report': 'logtool.cli.report:report',
    'simulate': 'logtool.cli.simulate:simulate',
    'tune': 'logtool.cli.tune:tune',
    'compare': 'logtool.cli.compare:compare',
    'fleet': 'logtool.cli.fleet:fleet',
}

__getattr__ = lazy_getattr(__name__, {'app': '._app', 'LazyGroup': '._app'})


def main() -> None:
    """Entry point of the `logtool` console script."""
    args = sys.argv[1:]
    if args[:1] == ['info']:
        from logtool.cli.info_core import fast_info

        if fast_info(args[1:]):
            return
    from logtool.cli._app import app

    app()


def entry() -> None:
    """The console script (and `python -m logtool`): `main`, then leave without the
    interpreter's teardown. Freeing a report's objects and numba's compiled code module by
    module takes ~0.5 s after the work is done; the output is flushed first, and a process
    with a thread or child process still running exits the normal way.

    BLAS runs on one thread unless the environment says otherwise: logtool's matrices are
    narrow (samples x at most a few dozen), where OpenBLAS's threads gain nothing and spin
    between calls on the CPU that the background identification (logtool.background) needs."""
    import os

    from logtool.background import BLAS_ENV

    for var in BLAS_ENV:
        os.environ.setdefault(var, '1')
    try:
        main()
        code: object = 0
    except SystemExit as exc:
        code = exc.code
    if not _alone():
        sys.exit(code)
    if code is not None and not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    import logging

    logging.shutdown()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        code = code or 1
    os._exit(code or 0)


def _alone() -> bool:
    """True when only the main thread runs and no child process is left to join."""
    import threading

    if any(t.is_alive() and not t.daemon for t in threading.enumerate()
           if t is not threading.main_thread()):
        return False
    mp = sys.modules.get('multiprocessing')
    return mp is None or not mp.active_children()
