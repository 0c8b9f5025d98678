"""`dgail report`'s every figure and table from the runs found in the given paths."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

from dgail.errors import DgailError
from dgail.report.plots import plot_demos, plot_methods, plot_seeds, plot_trajectories
from dgail.report.previews import video_previews
from dgail.report.results import (DEFAULTS_MARK, Curve, demos_points, load_curve,
                                  read_imitation_evals)
from dgail.report.runs import find_runs
from dgail.report.tables import demos_table, imitation_table, milestone_table, write_csv


def build_report(paths: list[str | Path], out: str | Path, beta: float = 0.9) -> list[Path]:
    """Every figure and table from the runs found in `paths`; returns the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    infos = find_runs(paths)
    written: list[Path] = []
    curves = {}
    for info in infos:
        try:
            curves[info.path] = load_curve(info.path, f"{info.setting} s{info.seed}")
        except DgailError:
            continue  # a run with no completed epoch yet
    for task in sorted({i.task for i in infos}):
        runs = [i for i in infos if i.task == task and i.path in curves]
        by_setting: dict[str, list[Curve]] = {}
        for i in runs:
            by_setting.setdefault(i.setting, []).append(curves[i.path])
        if by_setting:
            written.append(plot_methods(by_setting, out / f"fig4_success_{task}.png",
                                        f"{task}: success per epoch"))
        for setting, cs in sorted(by_setting.items()):
            if len(cs) > 1:
                name = setting.replace(" ", "_").replace("=", "-")
                written.append(plot_seeds(cs, out / f"fig67_seeds_{task}_{name}.png",
                                          f"{task}, {setting}: seeds"))
        evals = [(i, e) for i in runs for e in read_imitation_evals(i.path)]
        if evals:
            best = [e for i, e in evals if i.method == "dgail"] or [e for _, e in evals]
            written.append(plot_trajectories(best, out / f"fig5_trajectories_{task}.png",
                                             f"{task}: end-effector paths, expert (dashed) vs "
                                             f"policy (solid), goal *"))
    ordered = sorted((i for i in infos if i.path in curves),
                     key=lambda i: (i.task, i.setting, i.seed))
    several_tasks = len({i.task for i in ordered}) > 1
    all_curves = [replace(curves[i.path], label=f"{i.task}: {curves[i.path].label}")
                  if several_tasks else curves[i.path] for i in ordered]
    points = demos_points(infos)
    for task in sorted({t for t, _ in points}):
        lines = {m: by_n for (t, m), by_n in points.items() if t == task}
        defaults = {m: by_n for m, by_n in lines.items() if DEFAULTS_MARK in m}
        settings = {m: by_n for m, by_n in lines.items() if DEFAULTS_MARK not in m}
        # the figure: each method at its defaults where runs are; every setting beside it
        figures = [("", defaults, "methods at their defaults"),
                   ("_settings", settings, "by setting")] if defaults else \
            [("", settings, "by setting")]
        for name, drawn, what in figures:
            if any(len(by_n) > 1 for by_n in drawn.values()):
                written.append(plot_demos(drawn, out / f"fig_demos_{task}{name}.png",
                                          f"{task}: success vs demonstrations, {what}"))
    if points:
        (out / "demos.md").write_text(demos_table(points))
        written.append(out / "demos.md")
    (out / "milestones.md").write_text(milestone_table(all_curves))
    write_csv(all_curves, out / "curves.csv")
    written += [out / "milestones.md", out / "curves.csv"]
    previews = video_previews(infos, out / "videos")
    if previews:
        (out / "videos.md").write_text(previews)
        written.append(out / "videos.md")
    evals = [(i, e) for i in infos for e in read_imitation_evals(i.path)]
    if evals:
        md, table = imitation_table(evals)
        (out / "imitation.md").write_text(md)
        with open(out / "imitation.csv", "w", newline="") as f:
            csv.writer(f).writerows(table)
        written += [out / "imitation.md", out / "imitation.csv"]
    return written
