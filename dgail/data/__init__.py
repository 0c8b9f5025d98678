"""Demonstration datasets: HDF5 (native), LeRobot and Minari directories, read through one
function.

The data layer: it formats, reads, writes, converts and validates files (and keeps the resumable
parts of a recording in progress, dgail.data.parts), and imports nothing above it; what drives
envs, experts, the keyboard demonstrator or cameras to record is dgail.recording's and
dgail.teleop's (tests/test_layout.py checks the layers)."""

from __future__ import annotations

from pathlib import Path

from dgail.data.hdf5 import Demos, count_demos, read_demos, read_frames, validate_demos
from dgail.errors import DgailError


def is_lerobot_dir(path: Path) -> bool:
    return path.is_dir() and (path / "meta" / "info.json").is_file()


def load_demos(path: str | Path, task: str | None = None,
               max_episodes: int | None = None) -> Demos:
    """An .h5 file, a LeRobot dataset directory or a local Minari dataset (`minari:DIR` or its
    directory), checked (and against `task` if given); with `max_episodes` only the first that
    many episodes (all if it holds fewer)."""
    from dgail.data.minari import is_minari, read_minari

    if is_minari(path):
        return read_minari(path, task, max_episodes)
    path = Path(path)
    if is_lerobot_dir(path):
        from dgail.data.lerobot import read_lerobot

        return read_lerobot(path, task, max_episodes)
    if path.is_dir():
        raise DgailError(f"{path}: a directory but not a LeRobot dataset (no meta/info.json)")
    return read_demos(path, task, max_episodes)


def count_episodes(path: str | Path) -> int:
    """Episodes an .h5 file or a LeRobot dataset directory holds (an .h5 file's without reading
    its data; a LeRobot dataset is read)."""
    from dgail.data.minari import is_minari

    if is_minari(path) or Path(path).is_dir():
        return load_demos(path).n_episodes
    return count_demos(Path(path))


def load_frames(path: str | Path, episode: int, camera: str):
    """Frames (T+1, H, W, 3) uint8 of one episode and camera, from an .h5 file or a LeRobot
    dataset directory (decoded from its video)."""
    path = Path(path)
    if is_lerobot_dir(path):
        from dgail.data.lerobot import read_lerobot_frames

        return read_lerobot_frames(path, episode, camera)
    return read_frames(path, episode, camera)


__all__ = ["Demos", "count_episodes", "load_demos", "load_frames", "read_demos", "read_frames",
           "validate_demos", "is_lerobot_dir"]
