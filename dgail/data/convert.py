"""Demonstrations from one format to the other. To LeRobot: dgail.data.lerobot.export_lerobot
(through the official package). To HDF5: `export_hdf5`, from any dataset dgail reads; camera
frames are rendered afresh by replaying each episode (seed and actions, checked against the
states), so the HDF5 copy holds every frame losslessly, the final one too."""

from __future__ import annotations

from pathlib import Path

from dgail.data import load_demos
from dgail.data.hdf5 import write_demos
from dgail.errors import DgailError

COMPUTED = ("format_version", "episodes", "steps", "success_rate", "cameras")
"""File attributes write_demos derives from the data itself."""


def export_hdf5(source: str | Path, out: str | Path, force: bool = False,
                workers: int = 2) -> Path:
    """Write the demonstrations at `source` (a LeRobot directory or an .h5 file) as an HDF5
    file `out`, with the same camera frames (re-rendered at the recorded size)."""
    from dgail.data.record import FramePool

    source, out = Path(source), Path(out)
    if out.exists() and not force:
        raise DgailError(f"{out}: exists; pass --force to overwrite it")
    demos = load_demos(source)
    episodes = {"observation": demos.observations, "achieved_goal": demos.achieved_goals,
                "desired_goal": demos.desired_goals, "action": demos.actions,
                "env_reward": demos.rewards, "is_success": demos.is_success,
                "seed": demos.seeds}
    images = {}
    for camera, size in demos.cameras.items():
        pool = FramePool(demos.task, [camera], size, workers)
        try:
            images[camera] = pool(episodes)[camera]
        finally:
            pool.close()
    attrs = {k: v for k, v in demos.attrs.items() if k not in COMPUTED}
    attrs["source"] = str(source)
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_demos(out, episodes, attrs, images=images)
