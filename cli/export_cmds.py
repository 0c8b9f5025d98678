"""`dgail export` (also `dgail expert export`): a run's policy as a standalone, measured file."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from cli.app import app, console, expert_app, print_eval_table, user_errors


@user_errors
def export_policy(
    source: Path = typer.Argument(..., help="A run directory (an expert's or any method's) or a "
                                            "checkpoint file."),
    out: Path = typer.Argument(..., help="Policy file to write (.safetensors)."),
    episodes: int = typer.Option(1000, help="Held-out episodes to measure and record."),
    checkpoint: Optional[str] = typer.Option(
        None, help="Of a run directory: best (by monitor success; the default), last or epoch-N."),
    norm_clip: Optional[float] = typer.Option(
        None, "--norm-clip", help="Clip the normalised inputs at +-this many std instead of the "
                                  "clip trained with (recorded in the file)."),
    force: bool = typer.Option(False, help="Overwrite an existing file."),
):
    """Write a run's policy as a standalone file (loadable by `dgail eval`, and as an expert),
    its held-out success measured and recorded in it (how the builtin policies are made)."""
    from dgail.export import export_policy as export

    result = export(source, out, episodes, checkpoint=checkpoint, norm_clip=norm_clip,
                    force=force)
    print_eval_table(result, f"{result['method']} {result['task']}")
    console.print(f"wrote {out}")


app.command("export")(export_policy)
expert_app.command("export")(export_policy)  # the same command
