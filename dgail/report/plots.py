"""The report's matplotlib figures: success per epoch by setting (Fig. 4) and by seed (Figs.
6-7), end-effector paths (Fig. 5), success against the number of demonstrations; the
legend's placement and the axes every figure shares."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dgail.report.results import Curve, epochs_text


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_methods(groups: dict[str, list[Curve]], out: Path, title: str, beta: float = 0.9):
    """Fig. 4: per method (or setting) the EWMA success averaged over its seeds (over the epochs
    all of them ran, which the legend gives), the seeds' range shaded; the demonstrations'
    success rate dashed."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    demo = None
    for i, (label, curves) in enumerate(sorted(groups.items())):
        n = min(len(c.epochs) for c in curves)
        ew = np.stack([c.ewma(beta)[:n] for c in curves])
        xs = np.arange(1, n + 1)
        ax.plot(xs, ew.mean(0), color=f"C{i % 10}", linewidth=2,
                label=f"{label} ({len(curves)} seed{'s' * (len(curves) > 1)}, {n} epochs)")
        if len(curves) > 1:
            ax.fill_between(xs, ew.min(0), ew.max(0), color=f"C{i % 10}", alpha=0.15)
        demo = demo or next((c.demo_success for c in curves if c.demo_success is not None), None)
    if demo is not None:
        ax.axhline(demo, color="green", linestyle="--", linewidth=1,
                   label=f"demonstrations ({100 * demo:.1f} %)")
    _finish(ax, fig, out, title, f"EWMA (beta = {beta}) success; band: min-max over seeds")
    return out


LEGEND_INSIDE = 12
"""Legend entries that fit inside the axes; a figure with more puts them below, in columns."""
LEGEND_INSIDE_CHARS = 240
"""Characters of legend text (entries x the longest label) that fit inside the axes: settings
told apart by their options have long labels, and a few of them would cover the curves."""
LEGEND_ONE_COLUMN = 50
"""Labels longer than this many characters go below the axes one per line."""


def place_legend(ax, fig) -> int:
    """Inside the axes for up to LEGEND_INSIDE entries of short labels (returns 0); below them
    otherwise, in one column for long labels, else two or three, the figure growing by the
    legend's height so the axes keep their size (returns the number of columns)."""
    labels = ax.get_legend_handles_labels()[1]
    n, longest = len(labels), max(map(len, labels), default=0)
    if n <= LEGEND_INSIDE and n * longest <= LEGEND_INSIDE_CHARS:
        ax.legend(loc="best", fontsize=8)
        return 0
    ncol = 1 if longest > LEGEND_ONE_COLUMN else 2 if n <= 40 else 3
    width, height = fig.get_size_inches()
    fig.set_size_inches(width * (1.4 if ncol == 3 else 1), height + 0.13 * -(-n // ncol) + 0.4)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=ncol, fontsize=6,
              frameon=False)
    return ncol


def _finish(ax, fig, out: Path, title: str, note: str, xlabel: str = "epoch",
            ylabel: str = "success rate", note_top: bool = False):
    plt = _pyplot()
    ax.axhline(0.95, color="grey", linestyle=":", linewidth=1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3, which="both")
    place_legend(ax, fig)
    ax.text(0.01, 0.98 if note_top else 0.02, note, transform=ax.transAxes, fontsize=7,
            va="top" if note_top else "bottom", color="dimgrey")
    ax.set_title(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def plot_seeds(curves: list[Curve], out: Path, title: str, beta: float = 0.9):
    """Figs. 6-7: one EWMA line per seed."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, c in enumerate(curves):
        ax.plot(c.epochs + 1, c.ewma(beta), color=f"C{i % 10}", linewidth=1.5, label=c.label)
    _finish(ax, fig, out, title, f"EWMA (beta = {beta}) success, one line per seed")
    return out


def plot_trajectories(evals: list[dict], out: Path, title: str, n: int = 3):
    """Fig. 5: 3-D end-effector paths of the demonstration and the policy on the same tasks."""
    plt = _pyplot()
    fig = plt.figure(figsize=(6, 5), dpi=120)
    ax = fig.add_subplot(projection="3d")
    trajs = [t for e in evals for t in e.get("trajectories", [])][:n]
    for i, t in enumerate(trajs):
        demo, pol = np.array(t["demo_eef"]), np.array(t["policy_eef"])
        color = f"C{i % 10}"
        ax.plot(*demo.T, color=color, linestyle="--", linewidth=1.5,
                label="expert" if i == 0 else None)
        ax.plot(*pol.T, color=color, linewidth=1.5, label="policy" if i == 0 else None)
        ax.scatter(*np.array(t["goal"]), color=color, marker="*", s=80,
                   label="goal" if i == 0 else None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def point_epoch_labels(by_n: dict[int, list[tuple]]) -> dict[int, str]:
    """Per number of demos, 'E ep' when a line's points were trained for different epochs (so
    the figure says which points are comparable); {} when every point has the same epochs."""
    texts = {n: epochs_text(vals) for n, vals in by_n.items()}
    return {n: f"{t} ep" for n, t in texts.items()} if len(set(texts.values())) > 1 else {}


def plot_demos(points: dict[str, dict[int, list[tuple]]], out: Path, title: str) -> Path:
    """Success against the number of demonstrations (log x; demos_points values, (success,
    epoch) per seed): per method the mean over seeds, the seeds' range shaded, and each point
    labelled with its epochs where a line's points differ in them."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, (method, by_n) in enumerate(sorted(points.items())):
        ns = sorted(by_n)
        vals = [np.array([v[0] for v in by_n[n]]) for n in ns]
        lo, hi = min(map(len, vals)), max(map(len, vals))
        label = f"{method} ({lo if lo == hi else f'{lo}-{hi}'} seed{'s' * (hi > 1)})"
        means = {n: float(v.mean()) for n, v in zip(ns, vals)}
        ax.plot(ns, list(means.values()), marker="o", color=f"C{i % 10}", linewidth=2,
                label=label)
        ax.fill_between(ns, [v.min() for v in vals], [v.max() for v in vals],
                        color=f"C{i % 10}", alpha=0.15)
        for n, text in point_epoch_labels(by_n).items():
            ax.annotate(text, (n, means[n]), fontsize=7,
                        color=f"C{i % 10}", textcoords="offset points",
                        xytext=(4, 5 if i % 2 else -11))  # odd lines above, even below
    ax.set_xscale("log")
    _finish(ax, fig, out, title, "mean over seeds; band: min-max",
            xlabel="demonstrations (episodes)", ylabel="held-out success (last checkpoint)",
            note_top=True)
    return out
