"""Experiment V's table and figure: held-out success per method per kind of demonstrations.

Runs of one task and one number of demonstrations, each at its method's `dgail train` defaults,
that learned from different demonstration files (the expert's, a noisy expert's, a weaker
expert's, a person's...) are compared file by file: the file is the experiment's variable."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dgail.report.plots import _finish, _pyplot
from dgail.report.results import read_heldout_success
from dgail.report.runs import RunInfo


def quality_points(infos: list[RunInfo]) -> dict[tuple[str, int], dict[str, dict[str, list]]]:
    """(task, number of demos) -> demonstration file -> method -> held-out success of the last
    checkpoint per seed; only groups whose runs (at their method's defaults, with a held-out
    result) learned from two or more files."""
    groups: dict[tuple[str, int], dict[str, dict[str, list]]] = {}
    for info in infos:
        ev = read_heldout_success(info.path) if info.at_defaults and info.num_demos else None
        if ev is None:
            continue
        by_file = groups.setdefault((info.task, int(info.num_demos)), {})
        by_file.setdefault(info.options.get("demos"), {}).setdefault(info.method, []).append(
            float(ev["success_rate"]))
    return {key: by_file for key, by_file in groups.items() if len(by_file) > 1}


def demos_quality(infos: list[RunInfo], n: int) -> dict[str, float]:
    """File name -> the final-step success of the first `n` episodes each run learned from, for
    the files that can still be read where a run's config.json says."""
    from dgail.data import load_demos
    from dgail.errors import DgailError

    seen: dict[str, float] = {}
    for info in infos:
        path = _demos_path(info)
        name = info.options.get("demos")
        if name in seen or path is None:
            continue
        try:
            seen[name] = float(load_demos(path, max_episodes=n).success.mean())
        except (DgailError, OSError):
            continue
    return seen


def _demos_path(info: RunInfo) -> str | None:
    """The demonstration path of a run's config.json, if it still exists."""
    from dgail.runs import RunDir

    path = RunDir.open(info.path).config().get("demos")
    return path if path and Path(path).exists() else None


def quality_table(points: dict[tuple[str, int], dict[str, dict[str, list]]],
                  quality: dict[str, float] | None = None) -> str:
    """Markdown: per task and number of demos, one row per demonstration file (its own success
    where known), one column per method: mean held-out success over seeds (min-max, seeds)."""
    quality = quality or {}
    out = []
    for (task, n), by_file in sorted(points.items()):
        methods = sorted({m for by_method in by_file.values() for m in by_method})
        out += [f"{task}, {n} demonstrations: held-out success of the last checkpoint, mean "
                f"over seeds (min-max)", "",
                "| demonstrations | their success | " + " | ".join(methods) + " |",
                "|---|---|" + "---|" * len(methods)]
        for name, by_method in sorted(by_file.items()):
            own = quality.get(name)
            cells = []
            for m in methods:
                v = np.array(by_method.get(m, []))
                cells.append("-" if not len(v) else
                             f"{100 * v.mean():.1f} % ({100 * v.min():.1f}-{100 * v.max():.1f}, "
                             f"{len(v)} seed{'s' * (len(v) > 1)})")
            own_text = "?" if own is None else f"{100 * own:.0f} %"
            out.append(f"| {name} | {own_text} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def plot_quality(by_file: dict[str, dict[str, list]], out: Path, title: str) -> Path:
    """Grouped bars: per demonstration file, one bar per method (mean over seeds), each seed a
    dot on its bar."""
    plt = _pyplot()
    files = sorted(by_file)
    methods = sorted({m for by_method in by_file.values() for m in by_method})
    fig, ax = plt.subplots(figsize=(max(6.0, 1.4 * len(files) + 2), 4.2), dpi=120)
    width = 0.8 / len(methods)
    for j, m in enumerate(methods):
        xs = np.arange(len(files)) + (j - (len(methods) - 1) / 2) * width
        for x, name in zip(xs, files):
            vals = by_file[name].get(m, [])
            if not vals:
                continue
            ax.bar(x, np.mean(vals), width * 0.9, color=f"C{j % 10}",
                   label=m if name == next(f for f in files if by_file[f].get(m)) else None)
            ax.scatter([x] * len(vals), vals, color="black", s=8, zorder=3)
    ax.set_xticks(np.arange(len(files)), [Path(f).stem for f in files], rotation=15)
    _finish(ax, fig, out, title, "bar: mean over seeds; dots: seeds", xlabel="demonstrations",
            ylabel="held-out success (last checkpoint)", note_top=True)
    return out


def build_quality_report(infos: list[RunInfo], out: Path) -> list[Path]:
    """demos_quality.md and one figure per (task, N) where runs learned from several files."""
    points = quality_points(infos)
    written: list[Path] = []
    if not points:
        return written
    ns = {n for _, n in points}
    quality = demos_quality(infos, max(ns)) if len(ns) == 1 else {}
    (out / "demos_quality.md").write_text(quality_table(points, quality))
    written.append(out / "demos_quality.md")
    for (task, n), by_file in sorted(points.items()):
        written.append(plot_quality(by_file, out / f"fig_demos_quality_{task}_n{n}.png",
                                    f"{task}, {n} demonstrations of each kind"))
    return written
