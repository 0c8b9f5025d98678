"""The report's markdown tables and CSV files: milestones and curves (curves.csv), imitation
(Tables 1-2), success against the number of demonstrations."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from dgail.report.results import DEFAULTS_MARK, Curve, checkpoint_name, epochs_text
from dgail.report.runs import RunInfo


def milestone_table(curves: list[Curve], level: float = 0.95) -> str:
    """Markdown: per run, epochs done, the first epoch whose success (per epoch and EWMA) reaches
    `level`, final success and EWMA, the mean of the last 10 epochs and the wall time."""
    pct = f"{100 * level:g} %"
    lines = [f"| run | epochs | first epoch >= {pct} | epoch EWMA >= {pct} | final success | "
             "final EWMA | mean of last 10 | wall (min) |",
             "|---|---|---|---|---|---|---|---|"]
    for c in curves:
        raw, hit = c.first_raw_epoch_at(level), c.first_epoch_at(level)
        lines.append(f"| {c.label} | {len(c.epochs)} | {raw if raw else 'not reached'} | "
                     f"{hit if hit else 'not reached'} | {c.success[-1]:.2f} | "
                     f"{c.ewma()[-1]:.3f} | {c.tail_mean():.3f} | {c.wall_s[-1] / 60:.1f} |")
    return "\n".join(lines) + "\n"


def write_csv(curves: list[Curve], out: str | Path) -> None:
    with open(out, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run", "epoch", "episodes", "wall_s", "success", "success_ewma"])
        for c in curves:
            for row in zip(c.epochs, c.episodes, c.wall_s, c.success, c.ewma()):
                writer.writerow([c.label, *row])


def _epochs(evs: list[dict]) -> str:
    found = sorted({e["checkpoint_epoch"] for e in evs if e.get("checkpoint_epoch") is not None})
    return ", ".join(map(str, found)) if found else "?"


def imitation_table(rows: list[tuple[RunInfo, dict]]) -> tuple[str, list[list]]:
    """Tables 1-2: per task and setting, MSE (cm^2), completion time and success, mean over
    the runs (seeds) evaluated."""
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for info, ev in rows:
        groups.setdefault((info.task, info.setting, checkpoint_name(ev)), []).append(ev)
    lines = ["| task | setting | checkpoint | epochs trained | runs | trajectory MSE (cm²) | "
             "median task MSE (cm²) | completion time (steps) | success |",
             "|---|---|---|---|---|---|---|---|---|"]
    table = [["task", "setting", "checkpoint", "epochs_trained", "runs", "mse_cm2",
              "mse_cm2_median", "completion_time", "success_rate"]]
    for (task, setting, ckpt), evs in sorted(groups.items()):
        mse = float(np.mean([e["mse_cm2"] for e in evs]))
        median = float(np.mean([e.get("mse_cm2_median", np.nan) for e in evs]))
        ct = float(np.mean([e["completion_time"] for e in evs]))
        sr = float(np.mean([e["success_rate"] for e in evs]))
        epochs = _epochs(evs)
        lines.append(f"| {task} | {setting} | {ckpt} | {epochs} | {len(evs)} | {mse:.3f} | "
                     f"{median:.3f} | {ct:.2f} | {100 * sr:.1f} % |")
        table.append([task, setting, ckpt, epochs, len(evs), mse, median, ct, sr])
    return "\n".join(lines) + "\n", table


def demos_table(points: dict[tuple[str, str], dict[int, list[tuple]]]) -> str:
    """Markdown: per task, line (method at its defaults, or setting) and number of demos,
    held-out success over the seeds and the epochs their last checkpoints were taken at."""
    lines = ["| task | method | demos | seeds | epochs | held-out success, mean | min | max |",
             "|---|---|---|---|---|---|---|---|"]
    order = sorted(points, key=lambda key: (key[0], DEFAULTS_MARK not in key[1], key[1]))
    for task, method in order:
        for n, vals in sorted(points[(task, method)].items()):
            v = np.array([x[0] for x in vals])
            lines.append(f"| {task} | {method} | {n} | {len(v)} | {epochs_text(vals)} | "
                         f"{100 * v.mean():.1f} % | {100 * v.min():.1f} % | "
                         f"{100 * v.max():.1f} % |")
    return "\n".join(lines) + "\n"
