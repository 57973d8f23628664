"""The Typer application of the `logtool` command (built on first use of `logtool.cli.app`).

`logtool --help` lists the commands from their modules' docstrings (read with `ast`, not
imported), and only the command that runs is imported (with its numpy/scipy/matplotlib needs).
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
from typing import Any

import typer
from typer.core import TyperCommand, TyperGroup

from logtool.cli import COMMANDS


def _docstring(target: str) -> str:
    """Return the docstring of 'module:function' without importing the module ('' if none)."""
    module, func = target.split(':')
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        return ''
    try:
        with open(spec.origin, encoding='utf-8') as fh:
            tree = ast.parse(fh.read())
    except (OSError, SyntaxError, ValueError):
        return ''  # the caller imports the command instead
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.name == func:
            return ast.get_docstring(node) or ''
    return ''


class LazyGroup(TyperGroup):
    """A Typer group whose commands (COMMANDS) are imported on first use."""

    def list_commands(self, ctx: Any) -> list[str]:
        """Registered commands in registration order."""
        return [*COMMANDS, *(n for n in self.commands if n not in COMMANDS)]

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        """Import and build one command (cached)."""
        if cmd_name not in self.commands and cmd_name in COMMANDS:
            module, func = COMMANDS[cmd_name].split(':')
            sub = typer.Typer(add_completion=False, pretty_exceptions_enable=False,
                              rich_markup_mode=None)
            sub.command(cmd_name)(getattr(importlib.import_module(module), func))
            self.commands[cmd_name] = typer.main.get_command(sub)
        return self.commands.get(cmd_name)

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        """List the commands with their short help, importing none of them."""
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            doc = _docstring(COMMANDS[name]) if name in COMMANDS and name not in self.commands \
                else ''
            # no docstring found statically (decorated or assigned command): import it instead
            cmd = TyperCommand(name=name, help=doc) if doc else self.get_command(ctx, name)
            if cmd is None:
                continue
            if not cmd.hidden:
                rows.append((name, cmd.get_short_help_str(limit)))
        with formatter.section('Commands'):
            formatter.write_dl(rows)


app = typer.Typer(cls=LazyGroup, no_args_is_help=True, add_completion=False,
                  pretty_exceptions_enable=False,
                  rich_markup_mode=None,  # help texts hold units like [s], not markup
                  help='Flight-log import, replay and identification for multirotors.')


def _print_version(value: bool) -> None:
    if value:
        from importlib.metadata import PackageNotFoundError, version

        try:
            typer.echo(f'logtool {version("logtool")}')
        except PackageNotFoundError:
            typer.echo('logtool (not installed)')
        raise typer.Exit


@app.callback()
def _main(version: bool = typer.Option(False, '--version', is_eager=True, callback=_print_version,
                                       help='Print the version and exit.')) -> None:
    del version
