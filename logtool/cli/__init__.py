"""The `logtool` command line: a thin Typer layer over the library."""

from __future__ import annotations

import typer

from logtool.cli.inspect import export, info
from logtool.cli.report import report

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help='Flight-log import, replay and identification for multirotors.')

# commands: one line per command, each defined in its own module of logtool/cli/
app.command()(info)
app.command()(export)
app.command()(report)


def main() -> None:
    """Entry point of the `logtool` console script."""
    app()
