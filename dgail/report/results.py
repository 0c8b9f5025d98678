"""What a run directory holds for the report: its success curve (metrics.csv) and its
`dgail eval` results (eval/*.json), and the held-out success of runs grouped by their number
of demonstrations (Experiment IV's points)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dgail.errors import DgailError
from dgail.evaluation import ewma_series
from dgail.report.runs import RunInfo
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
        return self._first(self.ewma(beta) >= level)

    def first_raw_epoch_at(self, level: float = 0.95) -> int | None:
        """First epoch (1-based) whose own success (not smoothed) reaches `level`."""
        return self._first(self.success >= level)

    def tail_mean(self, n: int = 10) -> float:
        """Mean success over the last `n` epochs (all of them if fewer)."""
        return float(self.success[-n:].mean())

    def _first(self, hits: np.ndarray) -> int | None:
        idx = np.flatnonzero(hits)
        return int(self.epochs[idx[0]]) + 1 if len(idx) else None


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


def read_imitation_evals(run: Path) -> list[dict]:
    """The run's `dgail eval --mse` results, the newest per checkpoint (best / last / ...) and
    demonstration file: after a run is resumed and evaluated again, its older 'last' result
    describes a checkpoint that no longer exists and would otherwise be averaged in."""
    import json

    def age(item: tuple[Path, dict]) -> tuple[int, float, str]:
        path, ev = item
        epoch = ev.get("checkpoint_epoch")
        return (-1 if epoch is None else epoch, path.stat().st_mtime, path.name)

    found = [(p, json.loads(p.read_text())) for p in (run / "eval").glob("mse-*.json")]
    newest = {(checkpoint_name(ev), str(ev.get("demos"))): ev for _, ev in sorted(found, key=age)}
    return list(newest.values())


def checkpoint_name(ev: dict) -> str:
    """'best' or 'last' for a run's checkpoint, else the policy file's name."""
    return Path(ev["policy"]).stem


def read_heldout_success(run: Path, checkpoint: str = "last") -> dict | None:
    """The run's held-out success of `checkpoint` as `dgail eval RUN --checkpoint C` wrote it
    (evaluation.heldout_json_path, seed 0): the result over most tasks, then the newest."""
    import json

    found = []
    for path in (run / "eval").glob(f"heldout-{checkpoint}-n*-s0.json"):
        ev = json.loads(path.read_text())
        found.append((int(ev["episodes"]), path.stat().st_mtime, ev))
    return max(found, key=lambda item: item[:2])[2] if found else None


DEFAULTS_MARK = "(its defaults)"
"""Experiment IV's line of a method at its `dgail train` defaults for each N: '<method> (its
defaults)', whichever setting those are at that N."""


def demos_points(infos: list[RunInfo]) -> dict[tuple[str, str], dict[int, list[tuple]]]:
    """Experiment IV's data: per (task, line), number of demos -> (held-out success of the last
    checkpoint, its epoch), one per seed; runs without --num-demos or a held-out result are left
    out. A line is a run's label, or '<method> (its defaults)' for the runs at their method's
    defaults for their N (those count on both); where a task's runs learned from several
    demonstration files, each line '... on <file>' (quality.py tabulates them)."""
    points: dict[tuple[str, str], dict[int, list[tuple]]] = {}
    scored = [(info, read_heldout_success(info.path)) for info in infos if info.num_demos]
    scored = [(info, ev) for info, ev in scored if ev is not None]
    files: dict[str, set] = {}
    for info, _ in scored:
        files.setdefault(info.task, set()).add(info.options.get("demos"))
    for info, ev in scored:
        value = (float(ev["success_rate"]), ev.get("checkpoint_epoch"))
        lines = [info.label] + ([f"{info.method} {DEFAULTS_MARK}"] if info.at_defaults else [])
        if len(files[info.task]) > 1:  # demonstrations of several kinds: never pooled
            lines = [f"{line} on {info.options.get('demos')}" for line in lines]
        for line in lines:
            points.setdefault((info.task, line), {}).setdefault(
                int(info.num_demos), []).append(value)
    return points


def epochs_text(vals: list[tuple]) -> str:
    """The epochs of a point's last checkpoints ((success, epoch) per seed): '40', '6-20', '?'."""
    ep = sorted({x[1] for x in vals if x[1] is not None})
    return "?" if not ep else (f"{ep[0]}" if len(ep) == 1 else f"{ep[0]}-{ep[-1]}")
