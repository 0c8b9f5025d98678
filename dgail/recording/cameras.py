"""Camera frames of recorded episodes, rendered by replaying them (dgail.render) in worker
processes: for a recording with cameras (dgail.recording.experts) and for an HDF5 copy of any
dataset dgail reads (`export_hdf5`), whose frames are rendered afresh, so that it holds every frame
losslessly, the final one too."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dgail.data import load_demos
from dgail.data.convert import COMPUTED
from dgail.data.hdf5 import write_demos
from dgail.errors import DgailError

_RENDERER = None
"""The render env of this process (one per FramePool worker)."""


def _render_init(task, cameras, size):
    global _RENDERER
    from dgail.render import EpisodeRenderer

    _RENDERER = EpisodeRenderer(task, cameras, size)


def _render_one(seed, actions, observations):
    return _RENDERER.frames(seed, actions, observations)


class FramePool:
    """Camera frames of recorded episodes, replayed in `workers` processes (0: this one)."""

    def __init__(self, task: str, cameras, size, workers: int):
        self.cameras = list(cameras)
        self.pool = None
        if workers > 0:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self.pool = ProcessPoolExecutor(workers, mp.get_context("spawn"), _render_init,
                                            (task, self.cameras, tuple(size)))
        else:
            _render_init(task, self.cameras, tuple(size))

    def __call__(self, batch: dict) -> dict[str, np.ndarray]:
        args = list(zip(batch["seed"], batch["action"], batch["observation"]))
        if self.pool is None:
            episodes = [_render_one(*a) for a in args]
        else:
            episodes = list(self.pool.map(_render_one, *zip(*args)))
        return {c: np.stack([e[c] for e in episodes]) for c in self.cameras}

    def close(self) -> None:
        global _RENDERER
        if self.pool is not None:
            self.pool.shutdown()
        elif _RENDERER is not None:
            _RENDERER.close()
            _RENDERER = None


def export_hdf5(source: str | Path, out: str | Path, force: bool = False,
                workers: int = 2) -> Path:
    """Write the demonstrations at `source` (a LeRobot directory or an .h5 file) as an HDF5
    file `out`, with the same camera frames (re-rendered at the recorded size)."""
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
