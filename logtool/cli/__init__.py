"""The `logtool` command line: a thin Typer layer over the library."""

from __future__ import annotations

import typer

from logtool.cli.identify import identify
from logtool.cli.inspect import export, info
from logtool.cli.replay import replay
from logtool.cli.report import report
from logtool.cli.simulate import simulate

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  rich_markup_mode=None,  # help texts hold units like [s], not markup
                  help='Flight-log import, replay and identification for multirotors.')

# commands: one line per command, each defined in its own module of logtool/cli/
app.command()(identify)
app.command()(replay)
app.command()(info)
app.command()(export)
app.command()(report)
app.command()(simulate)


def main() -> None:
    """Entry point of the `logtool` console script."""
    app()
