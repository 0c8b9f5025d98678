"""Figures and tables from run directories (metrics.csv), with matplotlib."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dgail.errors import DgailError
from dgail.evaluation import ewma_series
from dgail.runs import RunDir


@dataclass
class Curve:
    label: str
    run: Path
    epochs: np.ndarray
    episodes: np.ndarray
    wall_s: np.ndarray
    success: np.ndarray
    demo_success: float | None

    def ewma(self, beta: float = 0.9) -> np.ndarray:
        return ewma_series(self.success, beta)

    def first_epoch_at(self, level: float = 0.95, beta: float = 0.9) -> int | None:
        """First epoch (1-based count of epochs done) whose EWMA success reaches `level`."""
        hits = np.flatnonzero(self.ewma(beta) >= level)
        return int(self.epochs[hits[0]]) + 1 if len(hits) else None


def load_curve(path: str | Path, label: str | None = None) -> Curve:
    run = RunDir.open(path)
    rows = run.metrics()
    if not rows:
        raise DgailError(f"{run.metrics_path}: no completed epochs")
    for key in ("epoch", "episodes", "eval/success_rate", "time/wall_s"):
        if key not in rows[0]:
            raise DgailError(f"{run.metrics_path}: missing column '{key}'")
    demo = rows[0].get("demo/success_rate")
    return Curve(
        label=label or run.path.name, run=run.path,
        epochs=np.array([int(r["epoch"]) for r in rows]),
        episodes=np.array([int(r["episodes"]) for r in rows]),
        wall_s=np.array([float(r["time/wall_s"]) for r in rows]),
        success=np.array([float(r["eval/success_rate"]) for r in rows]),
        demo_success=float(demo) if demo not in (None, "") else None)


def plot_success(curves: list[Curve], out: str | Path, title: str = "", x: str = "epoch",
                 beta: float = 0.9) -> Path:
    """Success per epoch (thin) and its EWMA (thick) per run; demo success rate dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, curve in enumerate(curves):
        color = f"C{i % 10}"
        xs = {"epoch": curve.epochs + 1, "episodes": curve.episodes,
              "minutes": curve.wall_s / 60}[x]
        ax.plot(xs, curve.success, color=color, alpha=0.3, linewidth=1)
        ax.plot(xs, curve.ewma(beta), color=color, linewidth=2, label=curve.label)
    demo = [c.demo_success for c in curves if c.demo_success is not None]
    if demo:
        ax.axhline(demo[0], color="green", linestyle="--", linewidth=1,
                   label=f"demonstrations ({100 * demo[0]:.1f} %)")
    ax.axhline(0.95, color="grey", linestyle=":", linewidth=1)
    ax.set_xlabel({"epoch": "epoch", "episodes": "training episodes",
                   "minutes": "wall-clock minutes"}[x])
    ax.set_ylabel("success rate")
    ax.text(0.01, 0.02, f"thin: per epoch, thick: EWMA (beta = {beta})", transform=ax.transAxes,
            fontsize=7, va="bottom", color="dimgrey")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def milestone_table(curves: list[Curve], level: float = 0.95) -> str:
    """Markdown: per run, epochs done, epoch where EWMA reaches `level`, final and best success."""
    lines = ["| run | epochs | epoch EWMA >= 95 % | final success | final EWMA | wall (min) |",
             "|---|---|---|---|---|---|"]
    for c in curves:
        hit = c.first_epoch_at(level)
        lines.append(f"| {c.label} | {len(c.epochs)} | {hit if hit else 'not reached'} | "
                     f"{c.success[-1]:.2f} | {c.ewma()[-1]:.3f} | {c.wall_s[-1] / 60:.1f} |")
    return "\n".join(lines) + "\n"


def write_csv(curves: list[Curve], out: str | Path) -> None:
    with open(out, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run", "epoch", "episodes", "wall_s", "success", "success_ewma"])
        for c in curves:
            for row in zip(c.epochs, c.episodes, c.wall_s, c.success, c.ewma()):
                writer.writerow([c.label, *row])
