"""`dgail`: parse options, build a config, call the dgail library, print with rich."""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape

from dgail.errors import DgailError

console = Console()
err_console = Console(stderr=True)

app = typer.Typer(no_args_is_help=False, add_completion=False, pretty_exceptions_enable=False,
                  help="Deterministic generative adversarial imitation learning on Fetch tasks.")
expert_app = typer.Typer(no_args_is_help=True, help="Train, evaluate and load DDPG+HER experts.")
app.add_typer(expert_app, name="expert")
demos_app = typer.Typer(no_args_is_help=True, help="Record, inspect, validate and export demos.")
app.add_typer(demos_app, name="demos")


def user_errors(fn):
    """Turn a DgailError into a one-line message and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except DgailError as exc:
            err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False,
                              soft_wrap=True)
            raise typer.Exit(2) from None

    return wrapper


def invoked_command(ctx: typer.Context) -> str:
    """The running command with every option spelled out, e.g. for a run's config.json."""
    words = ["dgail", *ctx.command_path.split()[1:]]
    for name, value in ctx.params.items():
        if value is None or value is False:
            continue
        flag = "--" + name.replace("_", "-")
        words += [flag] if value is True else [flag, str(value)]
    return " ".join(words)


def write_json_out(doc: dict, path: Optional[Path]) -> None:
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=2) + "\n")
        console.print(f"wrote {path}")


# ------------------------------------------------------------------------------ expert
from cli import demos_cmds, expert_cmds, report_cmds, sweep_cmds, train_cmds  # noqa: E402,F401  (register the subcommands)


def main() -> None:
    app()


if __name__ == "__main__":
    sys.exit(main())
