"""`dgail report`: the paper's figures and tables regenerated from run directories."""

from __future__ import annotations

from pathlib import Path
from typing import List

import typer

from cli.app import app, console, user_errors


@app.command("report")
@user_errors
def report(
    runs: List[Path] = typer.Argument(..., help="Run directories, or directories holding runs "
                                                "(e.g. a sweep's output root)."),
    out: Path = typer.Option(Path("report"), help="Output directory."),
):
    """Fig. 4 (success per method), Figs. 6-7 (per seed), Fig. 5 (trajectories, from
    `dgail eval --mse` results in the runs), Tables 1-2 (imitation.md) and a milestone table."""
    from dgail.report import build_report

    written = build_report(runs, out)
    milestones = out / "milestones.md"
    console.print(milestones.read_text())
    if (out / "imitation.md").is_file():
        console.print((out / "imitation.md").read_text())
    console.print("wrote " + ", ".join(str(p) for p in written))
