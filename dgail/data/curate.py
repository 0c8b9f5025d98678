"""Curating demonstrations: merge, filter and split datasets into new files.

Every operation chooses episodes of one or more sources (a `Selection`: a source and the indices
of its episodes to keep, in order) and `write_selection` writes them as a new HDF5 file, to a
temporary name renamed at the end, so an interrupted command leaves nothing at the target and
never touches its inputs. The written file follows `dgail demos record`'s rules: the success
rate and episode count are computed from the episodes written, and each episode keeps where it
came from (attributes `source_file` and `source_episode`); the file attribute `curated` names
the operation and its sources. Sources are any dataset `load_demos` reads (HDF5, LeRobot,
Minari); camera frames are copied (from a LeRobot video: decoded) when every source has the
same cameras.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from dgail.data import Demos, load_demos, load_frames
from dgail.data.convert import COMPUTED
from dgail.data.hdf5 import write_demos
from dgail.errors import DgailError
PER_SOURCE = ("expert", "expert_sha256", "record_seed", "exploration_noise", "only_success",
              "attempted_episodes", "created", "source", "curated")
"""Attributes that describe one recording: kept in `curated.sources`, not as the file's own."""


@dataclass(frozen=True)
class Selection:
    demos: Demos
    episodes: np.ndarray  # indices into demos, in output order


def load_sources(paths: Sequence[str | Path]) -> list[Demos]:
    """Every source, read and checked, before anything is written."""
    if not paths:
        raise DgailError("no input datasets given")
    return [load_demos(p) for p in paths]


def check_compatible(sources: Sequence[Demos], drop_images: bool = False) -> None:
    """One task, one episode length and (unless `drop_images`) one camera set across sources;
    the error names both files."""
    first = sources[0]
    for other in sources[1:]:
        pair = f"{first.path} and {other.path}"
        if other.task != first.task:
            raise DgailError(f"{pair}: different tasks ({first.task!r}, {other.task!r})")
        for name in ("observations", "desired_goals", "actions"):
            a, b = getattr(first, name).shape[1:], getattr(other, name).shape[1:]
            if a != b:
                raise DgailError(f"{pair}: different {name} shapes per episode ({a}, {b})")
        if not drop_images and other.cameras != first.cameras:
            raise DgailError(f"{pair}: different cameras ({_cameras(first)}, {_cameras(other)}); "
                             f"pass --drop-images to merge their states alone")


def _cameras(demos: Demos) -> str:
    return ", ".join(f"{c} {h}x{w}" for c, (h, w) in demos.cameras.items()) or "none"


def parse_episodes(spec: str, n: int) -> np.ndarray:
    """'0:100,250,-1' -> episode indices (Python slices and indices, negative from the end),
    in the order given, each once; out-of-range indices are an error."""
    chosen: list[int] = []
    for part in (p.strip() for p in spec.split(",")):
        if not part:
            continue
        try:
            if ":" in part:
                bounds = [int(b) if b.strip() else None for b in part.split(":")]
                if len(bounds) > 3:
                    raise ValueError
                chosen.extend(range(n)[slice(*bounds)])
            else:
                index = int(part)
                if not -n <= index < n:
                    raise DgailError(f"--episodes: episode {index} is out of range (the dataset "
                                     f"holds {n})")
                chosen.append(index % n)
        except ValueError:
            raise DgailError(f"--episodes: {part!r} is neither an index nor a start:stop "
                             f"range") from None
    return np.asarray(list(dict.fromkeys(chosen)), np.int64)


def first_success_steps(demos: Demos) -> np.ndarray:
    """1-based step of each episode's first success; -1 where it never succeeds."""
    hits = demos.is_success > 0.5
    return np.where(hits.any(axis=1), np.argmax(hits, axis=1) + 1, -1)


def filter_indices(demos: Demos, success_only: bool = False, episodes: str | None = None,
                   max_steps_to_success: int | None = None,
                   seeds: Sequence[int] | None = None) -> np.ndarray:
    """Indices of the episodes that pass every given filter (in `episodes`' order if given, else
    the file's); selecting nothing is an error."""
    n = demos.n_episodes
    order = parse_episodes(episodes, n) if episodes is not None else np.arange(n)
    keep = np.ones(n, bool)
    if success_only:
        keep &= demos.is_success[:, -1] > 0.5
    if max_steps_to_success is not None:
        first = first_success_steps(demos)
        keep &= (first > 0) & (first <= max_steps_to_success)
    if seeds is not None:
        keep &= np.isin(demos.seeds, np.asarray(list(seeds), np.int64))
    chosen = order[keep[order]]
    if len(chosen) == 0:
        raise DgailError(f"{demos.path}: the filters select no episode (of {n}); nothing written")
    return chosen


def split_indices(n: int, val: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A disjoint train / validation split of n episodes, the same for the same seed: a share
    `val` (rounded, at least one episode each side) drawn at random, each side in file order."""
    if not 0.0 < val < 1.0:
        raise DgailError(f"--val must be a share in (0, 1), not {val}")
    if n < 2:
        raise DgailError(f"a split needs at least 2 episodes, the dataset holds {n}")
    n_val = min(max(int(round(val * n)), 1), n - 1)
    picked = np.random.default_rng(seed).permutation(n)[:n_val]
    is_val = np.zeros(n, bool)
    is_val[picked] = True
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


class _Frames:
    """Camera frames of a selection, read one episode at a time as the writer asks for them."""

    def __init__(self, parts: Sequence[Selection], camera: str):
        self.index = [(s.demos.path, int(i)) for s in parts for i in s.episodes]
        self.camera = camera

    def __getitem__(self, i: int) -> np.ndarray:
        path, episode = self.index[i]
        return load_frames(path, episode, self.camera)

    def __len__(self) -> int:
        return len(self.index)


def _source_attrs(demos: Demos) -> dict[str, Any]:
    return {"path": str(demos.path), "episodes": demos.n_episodes,
            **{k: demos.attrs[k] for k in PER_SOURCE if k in demos.attrs}}


def write_selection(parts: Sequence[Selection], out: str | Path, operation: dict[str, Any],
                    drop_images: bool = False, force: bool = False) -> Path:
    """Write the chosen episodes of `parts`, in order, as a new HDF5 file `out` (see module doc);
    `operation` (JSON) goes into the `curated` attribute beside the sources."""
    out = Path(out)
    sources = [s.demos for s in parts]
    if out.exists() and not force:
        raise DgailError(f"{out}: exists; pass --force to overwrite it")
    if any(Path(s.path).resolve() == out.resolve() for s in sources if Path(s.path).exists()):
        raise DgailError(f"{out}: is one of the inputs; write to another file")
    check_compatible(sources, drop_images)
    if sum(len(s.episodes) for s in parts) == 0:
        raise DgailError(f"{out}: no episode selected; nothing written")

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(s.demos, name)[s.episodes] for s in parts])

    episodes = {"observation": cat("observations"), "achieved_goal": cat("achieved_goals"),
                "desired_goal": cat("desired_goals"), "action": cat("actions"),
                "env_reward": cat("rewards"), "is_success": cat("is_success"),
                "seed": cat("seeds")}
    episode_attrs = [{"source_file": str(s.demos.path), "source_episode": int(i)}
                     for s in parts for i in s.episodes]
    cameras = {} if drop_images else sources[0].cameras
    images = {camera: _Frames(parts, camera) for camera in cameras}
    attrs = {k: v for k, v in sources[0].attrs.items() if k not in COMPUTED + PER_SOURCE}
    attrs["curated"] = {**operation, "sources": [_source_attrs(d) for d in _unique(sources)]}
    experts = {str(d.attrs.get("expert")) for d in sources}
    if len(experts) == 1 and "expert" in sources[0].attrs:
        attrs["expert"] = sources[0].attrs["expert"]
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_demos(out, episodes, attrs, images=images, episode_attrs=episode_attrs)


def _unique(sources: Sequence[Demos]) -> list[Demos]:
    seen, out = set(), []
    for d in sources:
        if id(d) not in seen:
            seen.add(id(d))
            out.append(d)
    return out


# ------------------------------------------------------------------ the three operations

def merge_demos(paths: Sequence[str | Path], out: str | Path, drop_images: bool = False,
                force: bool = False) -> Path:
    """All episodes of every input, in the order given, as one file."""
    sources = load_sources(paths)
    check_compatible(sources, drop_images)
    parts = [Selection(d, np.arange(d.n_episodes)) for d in sources]
    return write_selection(parts, out, {"operation": "merge"}, drop_images, force)


def filter_demos(path: str | Path, out: str | Path, success_only: bool = False,
                 episodes: str | None = None, max_steps_to_success: int | None = None,
                 seeds: Sequence[int] | None = None, force: bool = False) -> Path:
    """The episodes of `path` that pass every given filter (see filter_indices)."""
    demos = load_demos(path)
    chosen = filter_indices(demos, success_only, episodes, max_steps_to_success, seeds)
    operation = {"operation": "filter", "success_only": success_only, "episodes": episodes,
                 "max_steps_to_success": max_steps_to_success,
                 "seeds": None if seeds is None else [int(s) for s in seeds]}
    return write_selection([Selection(demos, chosen)], out, operation, force=force)


def split_demos(path: str | Path, out_dir: str | Path, val: float = 0.1, seed: int = 0,
                force: bool = False) -> tuple[Path, Path]:
    """`out_dir/<name>-train.h5` and `out_dir/<name>-val.h5`: a disjoint split (split_indices)."""
    demos = load_demos(path)
    train, held = split_indices(demos.n_episodes, val, seed)
    out_dir = Path(out_dir)
    stem = Path(path).name.removesuffix(".h5")
    targets = out_dir / f"{stem}-train.h5", out_dir / f"{stem}-val.h5"
    for target in targets:  # both checked before either is written
        if target.exists() and not force:
            raise DgailError(f"{target}: exists; pass --force to overwrite it")
    operation = {"operation": "split", "val": val, "seed": seed}
    for target, chosen, side in zip(targets, (train, held), ("train", "val")):
        write_selection([Selection(demos, chosen)], target, {**operation, "side": side},
                        force=force)
    return targets
