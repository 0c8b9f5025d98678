"""`dgail report`: success curves and milestone tables from run directories."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from cli.main import app, console, user_errors


@app.command("report")
@user_errors
def report(
    runs: List[Path] = typer.Argument(..., help="Run directories (each with metrics.csv)."),
    out: Path = typer.Option(Path("report"), help="Output directory."),
    title: str = typer.Option("", help="Figure title."),
    labels: Optional[str] = typer.Option(None, help="Comma-separated labels, one per run."),
    x: str = typer.Option("epoch", help="x axis: epoch, episodes or minutes."),
):
    """Plot success (per epoch and EWMA) and write a Markdown milestone table and a CSV."""
    from dgail.report import load_curve, milestone_table, plot_success, write_csv

    names = labels.split(",") if labels else [None] * len(runs)
    curves = [load_curve(run, name) for run, name in zip(runs, names)]
    out.mkdir(parents=True, exist_ok=True)
    png = plot_success(curves, out / "success.png", title=title, x=x)
    table = milestone_table(curves)
    (out / "milestones.md").write_text(table)
    write_csv(curves, out / "curves.csv")
    console.print(table)
    console.print(f"wrote {png}, {out / 'milestones.md'}, {out / 'curves.csv'}")
