"""Minari datasets (Farama's offline-RL format, the successor of D4RL), read and written through
the `minari` package (0.5.x; its writer needs `minari[create]`).

Written (`dgail.data.convert.export_minari`): one Minari episode per demonstration, through minari's own
`create_dataset_from_buffers`, with the observations as gymnasium-robotics' dict
(`observation`, `achieved_goal`, `desired_goal`; T+1 rows), the actions, the rewards the env
gave, terminations (never: Fetch tasks do not end early) and truncations (at the last step: the
time limit), `infos["is_success"]` after the reset and after each step, the reset seed as the
episode's seed, and the env spec, so `MinariDataset(DIR / "data").recover_environment()` makes
the Fetch env again. DIR is a dataset directory: put it under `MINARI_DATASETS_PATH` as
`<dataset_id>` for `minari.load_dataset(dataset_id)`, or let
`dgail.data.convert.install_minari` (`dgail demos export FILE --to minari --install`) write it
into Minari's local datasets root by id (namespace/name-vN). Metadata: `minari_metadata`.

Read (`read_minari`): a local dataset directory (DIR or DIR/data); nothing is downloaded. Its
env must be a Fetch task dgail knows. `is_success` comes from `infos["is_success"]` when the
dataset recorded infos, else from the Fetch sparse reward (0 at the goal, -1 elsewhere). Seeds
missing from a dataset read as -1 (replay-based commands then refuse those episodes).
"""

from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path

import numpy as np

from dgail.errors import DgailError

PREFIX = "minari:"
GOAL_KEYS = ("observation", "achieved_goal", "desired_goal")


def require_minari():
    try:
        import minari
    except ImportError:
        raise DgailError("Minari datasets need the minari package: "
                         "pip install -e '.[minari]'") from None
    return minari


def data_dir(path: str | Path) -> Path | None:
    """The directory holding a Minari dataset's metadata.json (DIR/data or DIR), or None."""
    path = Path(str(path).removeprefix(PREFIX))
    for candidate in (path / "data", path):
        if (candidate / "metadata.json").is_file():
            return candidate
    return None


def is_minari(path: str | Path) -> bool:
    return str(path).startswith(PREFIX) or data_dir(path) is not None


def _task_of(env_id_: str | None, where: Path) -> str:
    from dgail.envs import TASKS

    tasks = {v: k for k, v in TASKS.items()}
    if env_id_ not in tasks:
        raise DgailError(f"{where}: a Minari dataset of env {env_id_!r}, not a Fetch task dgail "
                         f"knows ({', '.join(tasks)})")
    return tasks[env_id_]


def read_minari(path: str | Path, task: str | None = None, max_episodes: int | None = None):
    """A local Minari dataset as `Demos` (see the module doc)."""
    from dgail.data.hdf5 import FORMAT_VERSION, Demos
    from dgail.envs import EPISODE_STEPS

    where = Path(str(path).removeprefix(PREFIX))
    found = data_dir(where)
    if found is None:
        raise DgailError(f"{where}: not a Minari dataset (no metadata.json in it or in its data/)")
    minari = require_minari()
    try:
        dataset = minari.MinariDataset(found)
    except (ValueError, KeyError, OSError) as exc:
        raise DgailError(f"{where}: not a readable Minari dataset ({exc})") from None
    env_spec = dataset.spec.env_spec
    found_task = _task_of(env_spec.id if env_spec is not None else None, where)
    if task is not None and found_task != task:
        raise DgailError(f"{where}: demonstrations are for task {found_task!r}, not {task!r}")
    indices = list(dataset.episode_indices[:max_episodes])
    if not indices:
        raise DgailError(f"{where}: no episodes")
    seeds = [m.get("seed") for m in dataset.storage.get_episode_metadata(indices)]
    arrays = {k: [] for k in ("observations", "achieved_goals", "desired_goals", "actions",
                              "rewards", "is_success")}
    for episode in dataset.iterate_episodes(indices):
        obs = episode.observations
        if not isinstance(obs, dict) or any(k not in obs for k in GOAL_KEYS):
            raise DgailError(f"{where}: episode {episode.id}: observations must be a dict with "
                             f"keys {', '.join(GOAL_KEYS)}")
        steps = len(episode.actions)
        if steps != EPISODE_STEPS:
            raise DgailError(f"{where}: episode {episode.id} has {steps} steps, expected "
                             f"{EPISODE_STEPS} (a full Fetch episode)")
        arrays["observations"].append(obs["observation"])
        arrays["achieved_goals"].append(obs["achieved_goal"])
        arrays["desired_goals"].append(obs["desired_goal"])
        arrays["actions"].append(episode.actions)
        arrays["rewards"].append(episode.rewards)
        infos = episode.infos or {}
        if "is_success" in infos and len(infos["is_success"]) == steps + 1:
            arrays["is_success"].append(np.asarray(infos["is_success"])[1:])
        else:  # the Fetch sparse reward: 0 where the goal is met, -1 elsewhere
            arrays["is_success"].append(np.asarray(episode.rewards) + 1.0)
    stacked = {k: np.stack(v).astype(np.float32) for k, v in arrays.items()}
    success = (stacked["is_success"][:, -1] > 0.5).astype(np.int64)
    n, horizon = stacked["actions"].shape[:2]
    attrs = {
        "format_version": FORMAT_VERSION, "task": found_task, "env_id": env_spec.id,
        "env_kwargs": {}, "episodes": n, "steps": n * horizon,
        "success_rate": float(success.mean()),
        "expert": {"name": "minari", "dataset_id": dataset.spec.dataset_id,
                   "algorithm": dataset.storage.metadata.get("algorithm_name")},
        "source": str(where),
    }
    demos = Demos(path=where, attrs=attrs, eef_pos=stacked["observations"][..., :3].copy(),
                  seeds=np.asarray([-1 if s is None else s for s in seeds], np.int64),
                  success=success, **stacked)
    _check_shapes(demos, where)
    return demos


def _check_shapes(demos, where: Path) -> None:
    from dgail.envs import task_spec

    spec = task_spec(demos.task)
    for name, dim in (("observations", spec.obs_dim), ("desired_goals", spec.goal_dim),
                      ("actions", spec.action_dim)):
        if getattr(demos, name).shape[-1] != dim:
            raise DgailError(f"{where}: {name} have {getattr(demos, name).shape[-1]} columns, "
                             f"expected {dim} for {demos.task}")
        if not np.all(np.isfinite(getattr(demos, name))):
            raise DgailError(f"{where}: {name} hold NaN or infinite values")


def default_dataset_id(out: Path) -> str:
    """DIR's name if it is a Minari id (`name-v<k>`), else `<name>-v0`."""
    name = out.name
    return name if re.fullmatch(r"[\w.-]+-v\d+", name) else f"{name}-v0"


INSTALL_ID_EXAMPLE = "dgail/push/expert-v0"


def check_install_id(dataset_id: str) -> str:
    """`dataset_id` if it is a Minari id with a namespace and a version (namespace/name-vN,
    minari's own grammar: letters, digits, '-' and '_'), else a DgailError."""
    from minari.dataset.minari_dataset import parse_dataset_id

    require_minari()
    try:
        namespace, _, version = parse_dataset_id(dataset_id)
    except (ValueError, TypeError):  # (0.5.4 raises TypeError on an id without -vN)
        namespace = version = None
    if namespace is None or version is None or "//" in dataset_id:
        raise DgailError(f"--dataset-id {dataset_id!r}: a Minari id for --install is "
                         f"namespace/name-vN, e.g. {INSTALL_ID_EXAMPLE} (letters, digits, - "
                         f"and _; the namespace may have levels)")
    return dataset_id


def default_install_id(task: str, source: str | Path) -> str:
    """dgail/<task>/<the source's name>-v0 (its own -v<k> kept), in Minari's grammar."""
    name = Path(str(source).removeprefix(PREFIX).rstrip("/")).name
    name = name.removesuffix(".h5").removesuffix(".hdf5")
    name = re.sub(r"[^-\w]+", "-", name).strip("-_") or "demos"
    return f"dgail/{task}/{default_dataset_id(Path(name))}"


REQUIRED = ("gymnasium", "gymnasium-robotics", "mujoco")
"""dgail's own requirements a dataset records for remaking its env (`requirements`)."""


def minari_metadata(demos, source: str | Path, author: str = "dgail",
                    author_email: str | None = None) -> dict:
    """The metadata minari's `create_dataset_from_buffers` documents, for `demos`.

    ref_min_score / ref_max_score are left out: Minari's normalised score is D4RL's
    (return - random) / (expert - random), and a Fetch return only counts the steps away from
    the goal, which is not how these tasks are scored (success at the last step); minari would
    also fill in a missing ref_min_score by running 100 episodes of a random policy."""
    from importlib import metadata

    from dgail.versions import __version__
    from dgail.envs import env_id

    expert = demos.attrs.get("expert")
    recorder = expert.get("name") if isinstance(expert, dict) else expert
    try:
        requirements = [r for r in metadata.requires("dgail") or []
                        if re.match(r"[\w-]+", r).group(0) in REQUIRED and ";" not in r]
    except metadata.PackageNotFoundError:
        requirements = None
    doc = {
        "algorithm_name": str(recorder) if recorder is not None else "unknown",
        "author": author, "code_permalink": f"dgail {__version__}",
        "requirements": requirements,
        "description": (f"{demos.n_episodes} demonstrations of {env_id(demos.task)} "
                        f"(dgail task {demos.task}) recorded by {recorder or 'an unknown policy'}"
                        f", written by dgail {__version__} from {source}; success rate "
                        f"{demos.success_rate:.3f} at the last step. Observations are the env's "
                        f"dict (observation, achieved_goal, desired_goal), infos['is_success'] "
                        f"after the reset and each step, the episode seed the reset seed."),
    }
    if author_email:
        doc["author_email"] = author_email
    return doc


@contextlib.contextmanager
def _datasets_root(root: Path):
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = before
