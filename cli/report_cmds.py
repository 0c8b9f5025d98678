"""`dgail report`: the paper's figures and tables regenerated from run directories."""

from __future__ import annotations

from pathlib import Path
from typing import List

import typer

from dgail_cli.app import app, console, user_errors


@app.command("report")
@user_errors
def report(
    runs: List[Path] = typer.Argument(..., help="Run directories, or directories holding runs "
                                                "(e.g. a sweep's output root)."),
    out: Path = typer.Option(Path("report"), help="Output directory."),
):
    """Fig. 4 (success per method), Figs. 6-7 (per seed), Fig. 5 (trajectories, from
    `dgail eval --mse` results in the runs), Tables 1-2 (imitation.md), a milestone table,
    success against the number of demonstrations (demos.md) and, for runs that learned from
    different demonstration files, success per kind of demonstrations (demos_quality.md)."""
    from dgail.report import build_quality_report, build_report, find_runs

    written = build_report(runs, out)
    written += build_quality_report(find_runs(runs), out)
    milestones = out / "milestones.md"
    console.print(milestones.read_text())
    for table in ("imitation.md", "demos_quality.md"):
        if (out / table).is_file():
            console.print((out / table).read_text())
    console.print("wrote " + ", ".join(str(p) for p in written))
