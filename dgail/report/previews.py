"""Rollout previews in the report: the GIFs `dgail eval RUN --video RUN/videos` wrote, copied
beside the report and embedded in a markdown page with links to the runs' MP4s."""

from __future__ import annotations

from pathlib import Path


VIDEO_DIR = "videos"
"""Where `dgail eval RUN --video RUN/videos` puts a run's MP4s and preview, for the report."""


def video_previews(infos, out: Path) -> str:
    """Copy each run's GIF previews (RUN/videos/*-preview.gif) to `out` and return a markdown
    page embedding them, with links to the run's MP4s; '' if no run has videos."""
    import shutil

    lines = []
    for info in sorted(infos, key=lambda i: (i.task, i.setting, i.seed)):
        folder = Path(info.path) / VIDEO_DIR
        for gif in sorted(folder.glob("*-preview.gif")):
            out.mkdir(parents=True, exist_ok=True)
            name = f"{info.task}_{info.setting}_s{info.seed}".replace(" ", "_").replace("=", "-")
            shutil.copyfile(gif, out / f"{name}.gif")
            videos = ", ".join(f"[{p.name}]({p.resolve()})" for p in sorted(folder.glob("*.mp4")))
            lines += [f"### {info.task}, {info.setting}, seed {info.seed}", "",
                      f"![{name}]({VIDEO_DIR}/{name}.gif)", "", f"MP4s: {videos or 'none'}", ""]
    return "# Rollouts\n\n" + "\n".join(lines) if lines else ""
