"""Demonstrations from one format to the other. To LeRobot: dgail.data.lerobot.export_lerobot
(through the official package). To Minari: `export_minari` (through the minari package; the
format in dgail.data.minari). To HDF5: dgail.recording.cameras.export_hdf5, from any dataset
dgail reads; it renders the camera frames afresh by replaying each episode (seed and actions,
checked against the states), which is the recording layer's work, above this one."""

from __future__ import annotations

import os
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np

from dgail.data import load_demos
from dgail.errors import DgailError

COMPUTED = ("format_version", "episodes", "steps", "success_rate", "cameras")
"""File attributes write_demos derives from the data itself."""


def export_minari(source: str | Path, out: str | Path, dataset_id: str | None = None,
                  force: bool = False, author: str = "dgail",
                  author_email: str | None = None) -> Path:
    """Write the demonstrations at `source` (any dataset dgail reads) as the Minari dataset
    directory `out` (see dgail.data.minari's doc). Built in a temporary directory beside `out`
    and moved into place at the end: an interrupted export leaves nothing at `out`."""
    from dgail.data.minari import default_dataset_id

    out = Path(out)
    if out.exists() and not force:
        raise DgailError(f"{out}: exists; pass --force to replace it")
    demos = load_demos(source)  # camera frames stay in the source: Minari holds the states
    dataset_id = dataset_id or default_dataset_id(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.name}.") as tmp:
        built = _build_minari(demos, source, dataset_id, Path(tmp), author, author_email)
        if out.exists():
            shutil.rmtree(out) if out.is_dir() else out.unlink()
        os.replace(built, out)
    return out


def install_minari(source: str | Path, dataset_id: str | None = None, author: str = "dgail",
                   author_email: str | None = None) -> tuple[str, Path]:
    """Write the demonstrations at `source` into Minari's local datasets root (minari's
    `get_dataset_path`: $MINARI_DATASETS_PATH, else ~/.minari/datasets) as `dataset_id`
    (namespace/name-vN; default dgail/<task>/<source's name>-v0), where `minari.load_dataset`,
    `minari list local` and `minari show` find it. An id that exists already is refused, never
    replaced; the dataset is built in a hidden directory of the root (which minari does not
    list) and moved into place at the end. Returns (id, directory)."""
    from dgail.data.minari import check_install_id, default_install_id, require_minari

    if dataset_id is not None:
        check_install_id(dataset_id)
    demos = load_demos(source)
    dataset_id = check_install_id(dataset_id or default_install_id(demos.task, source))
    require_minari()
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.namespace import create_namespace, list_local_namespaces
    from minari.storage import get_dataset_path

    root, target = get_dataset_path(), get_dataset_path(dataset_id)
    _refuse_taken(dataset_id, root, target)
    with tempfile.TemporaryDirectory(dir=root, prefix=".dgail-") as tmp:
        built = _build_minari(demos, source, dataset_id, Path(tmp), author, author_email)
        _refuse_taken(dataset_id, root, target)  # (made meanwhile)
        namespace = parse_dataset_id(dataset_id)[0]
        if namespace not in list_local_namespaces():  # as create_dataset_from_buffers does
            create_namespace(namespace)
        os.replace(built, target)
    return dataset_id, target


def _refuse_taken(dataset_id: str, root: Path, target: Path) -> None:
    if target.exists():
        raise DgailError(f"Minari dataset {dataset_id} exists already ({target}); give another "
                         f"--dataset-id (e.g. a higher -v<k>) or remove it first "
                         f"(minari delete {dataset_id})")
    for parent in target.relative_to(root).parents[:-1]:  # a namespace, not inside a dataset
        if (root / parent / "data").exists():
            raise DgailError(f"--dataset-id {dataset_id}: {parent.as_posix()} is a Minari "
                             f"dataset, not a namespace")


def _build_minari(demos, source, dataset_id: str, root: Path, author: str,
                  author_email: str | None) -> Path:
    """`demos` as the Minari dataset `dataset_id`, created through minari's own
    `create_dataset_from_buffers` with `root` as the datasets root; returns its directory."""
    from dgail.data.minari import _datasets_root, minari_metadata, require_minari
    from dgail.envs import make_env

    minari = require_minari()
    from minari.data_collector.episode_buffer import EpisodeBuffer

    env = make_env(demos.task)
    try:
        compute_reward = env.unwrapped.compute_reward
        buffers = []
        for i in range(demos.n_episodes):
            reset_success = 1.0 + float(compute_reward(demos.achieved_goals[i, 0],
                                                       demos.desired_goals[i, 0], {}))
            steps = demos.actions.shape[1]
            buffers.append(EpisodeBuffer(
                id=i, seed=int(demos.seeds[i]) if demos.seeds[i] >= 0 else None,
                observations={"observation": demos.observations[i].astype(np.float64),
                              "achieved_goal": demos.achieved_goals[i].astype(np.float64),
                              "desired_goal": demos.desired_goals[i].astype(np.float64)},
                actions=demos.actions[i].astype(np.float32),
                rewards=demos.rewards[i].astype(np.float64).tolist(),
                terminations=[False] * steps, truncations=[False] * (steps - 1) + [True],
                infos={"is_success": np.concatenate([[reset_success],
                                                     demos.is_success[i]]).astype(np.float64)}))
        with _datasets_root(root), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # minari's notes on unset metadata
            minari.create_dataset_from_buffers(
                dataset_id, buffers, env=env, eval_env=env.spec,
                **minari_metadata(demos, source, author, author_email))
    finally:
        env.close()
    return root / dataset_id
