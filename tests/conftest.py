import os

# Tests never reach the network nor report usage: set before anything imports huggingface_hub,
# datasets (lerobot) or ray. An explicit setting in the environment wins.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from helpers import invoke  # noqa: E402


@pytest.fixture
def cli():
    """Invoke the real `dgail` Typer app; returns the click Result (helpers.invoke)."""
    return invoke


@pytest.fixture(scope="session")
def demo_file(tmp_path_factory):
    """Six real push episodes (a scripted reach-towards-the-block policy) in a real HDF5 file."""
    from dgail.data.hdf5 import write_demos
    from dgail.envs import VecEnv, rollout, task_seeds

    def scripted(obs, goal):
        return np.clip(np.concatenate([10 * (obs[:, 3:6] - obs[:, :3]), np.zeros((len(obs), 1))],
                                      axis=1), -1, 1).astype(np.float32)

    with VecEnv("push", 6, workers=0) as venv:
        episodes = rollout(venv, scripted, task_seeds("record", 0, 6))
    path = tmp_path_factory.mktemp("demos") / "scripted.h5"
    return write_demos(path, episodes, {"task": "push", "env_id": "FetchPush-v4"})
