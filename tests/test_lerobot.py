"""LeRobot export through the official package, and import back (pyarrow only)."""

import importlib.util
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from dgail.data import load_demos, load_frames, read_demos
from dgail.data.hdf5 import write_demos
from dgail.envs import VecEnv, rollout, task_seeds
from dgail.errors import DgailError

HAVE_LEROBOT = importlib.util.find_spec("lerobot") is not None
# scripts/test.sh sets this in the LeRobot venv, so these tests fail there instead of skipping
REQUIRED = os.environ.get("DGAIL_REQUIRE_LEROBOT") == "1"
needs_lerobot = pytest.mark.skipif(not HAVE_LEROBOT and not REQUIRED,
                                   reason="lerobot not installed (scripts/test.sh runs these)")
FIXTURE = Path(__file__).parent / "data" / "push_lerobot"


@pytest.fixture(scope="module")
def h5(tmp_path_factory):
    rng = np.random.default_rng(0)

    def policy(obs, goal):
        return rng.uniform(-1, 1, (len(obs), 4)).astype(np.float32)

    with VecEnv("push", 3, workers=0) as venv:
        episodes = rollout(venv, policy, task_seeds("record", 5, 3))
    path = tmp_path_factory.mktemp("lr") / "push.h5"
    return write_demos(path, episodes, {"task": "push", "env_id": "FetchPush-v4",
                                        "record_seed": 5})


def assert_same(a, b):
    for key in ("observations", "achieved_goals", "desired_goals", "actions", "rewards",
                "is_success", "eef_pos", "seeds", "success"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    assert a.task == b.task and a.success_rate == b.success_rate


@needs_lerobot
def test_export_loads_in_lerobot_with_equal_frames(h5, tmp_path, cli):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = tmp_path / "push_lerobot"
    result = cli("demos", "export", h5, "--to", "lerobot", out)
    assert result.exit_code == 0, result.output
    src = read_demos(h5)
    dataset = LeRobotDataset("dgail/push", root=out)
    assert dataset.num_episodes == 3 and dataset.num_frames == 150 and dataset.fps == 25
    for index in (0, 49, 50, 137):
        ep, t = divmod(index, 50)
        frame = dataset[index]
        np.testing.assert_array_equal(frame["observation.state"].numpy(), src.observations[ep, t])
        np.testing.assert_array_equal(frame["action"].numpy(), src.actions[ep, t])
        np.testing.assert_array_equal(frame["next.observation.eef_pos"].numpy(),
                                      src.eef_pos[ep, t + 1])
        assert int(frame["episode_seed"]) == src.seeds[ep]
        assert frame["task"] == "push the block to the goal"
    assert_same(load_demos(out, task="push"), src)  # and back, losslessly
    assert cli("demos", "validate", out).exit_code == 0
    if os.environ.get("DGAIL_UPDATE_FIXTURE") == "1":
        shutil.rmtree(FIXTURE, ignore_errors=True)
        shutil.copytree(out, FIXTURE)


@needs_lerobot
def test_record_straight_to_lerobot(tmp_path, cli):
    out = tmp_path / "rec"
    result = cli("demos", "record", "--n", "4", "--n-envs", "4", "--format", "lerobot",
                 "--out", out)
    assert result.exit_code == 0, result.output
    demos = load_demos(out)
    assert demos.n_episodes == 4 and demos.attrs["task"] == "push"
    assert 0.0 <= demos.success_rate <= 1.0
    assert not (tmp_path / "rec.h5").exists()


def test_a_lerobot_written_directory_reads_without_lerobot(cli):
    """tests/data/push_lerobot was written by lerobot 0.4.4 (DGAIL_UPDATE_FIXTURE=1 rewrites it)."""
    demos = load_demos(FIXTURE, task="push")
    assert demos.n_episodes == 3 and demos.observations.shape == (3, 51, 25)
    np.testing.assert_array_equal(demos.eef_pos, demos.observations[..., :3])
    np.testing.assert_array_equal(demos.seeds, task_seeds("record", 5, 3))
    result = cli("demos", "info", FIXTURE)
    assert result.exit_code == 0 and "push" in result.output
    with pytest.raises(DgailError, match="not 'pick-and-place'"):
        load_demos(FIXTURE, task="pick-and-place")


def parquet_episodes(root):
    """The frames of a LeRobot directory read with pyarrow alone (independently of dgail's
    reader), as {column: (episodes, T, dim)} in (episode_index, frame_index) order, column names
    as docs/datasets.md documents them."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    paths = sorted((root / "data").glob("**/*.parquet"))
    table = pa.concat_tables([pq.read_table(p) for p in paths])
    table = table.sort_by([("episode_index", "ascending"), ("frame_index", "ascending")])
    n = len(set(table.column("episode_index").to_pylist()))
    out = {}
    for name in table.column_names:
        column = np.array(table.column(name).to_pylist())
        out[name] = column.reshape(n, len(column) // n, -1)
    return out


def test_the_reader_gives_the_documented_columns_of_the_parquet_files():
    """load_demos(DIR) against the parquet columns read directly: a reader that mixed up two
    features (say the achieved and the desired goal) would not survive this."""
    demos = load_demos(FIXTURE, task="push")
    cols = parquet_episodes(FIXTURE)
    horizon = cols["action"].shape[1]
    assert demos.actions.shape == (3, horizon, 4) and horizon == 50
    pairs = {"observations": ("observation.state", "next.observation.state"),
             "achieved_goals": ("observation.achieved_goal", "next.observation.achieved_goal"),
             "eef_pos": ("observation.eef_pos", "next.observation.eef_pos")}
    for attr, (now, after) in pairs.items():
        value = getattr(demos, attr)
        np.testing.assert_array_equal(value[:, :horizon], cols[now], err_msg=attr)
        np.testing.assert_array_equal(value[:, 1:], cols[after], err_msg=attr)
    np.testing.assert_array_equal(demos.desired_goals[:, :horizon], cols["observation.goal"])
    np.testing.assert_array_equal(demos.actions, cols["action"])
    np.testing.assert_array_equal(demos.rewards, cols["next.reward"][..., 0])
    np.testing.assert_array_equal(demos.is_success, cols["next.success"][..., 0])
    np.testing.assert_array_equal(demos.seeds, cols["episode_seed"][:, 0, 0])
    # and what the columns mean in Fetch push: the achieved goal is the block's position
    # (observation 3:6), the desired goal is fixed within an episode and is not the block
    np.testing.assert_array_equal(demos.achieved_goals, demos.observations[..., 3:6])
    assert np.all(demos.desired_goals == demos.desired_goals[:, :1])
    assert not np.allclose(demos.achieved_goals, demos.desired_goals)
    reward = -(np.linalg.norm(demos.achieved_goals[:, 1:] - demos.desired_goals[:, 1:],
                              axis=-1) > 0.05).astype(np.float32)
    np.testing.assert_array_equal(demos.rewards, reward)  # Fetch's sparse reward, recomputed


@pytest.mark.skipif(HAVE_LEROBOT, reason="checks the message shown when lerobot is missing")
def test_export_without_lerobot_says_how_to_install(h5, tmp_path, cli):
    result = cli("demos", "export", h5, "--to", "lerobot", tmp_path / "x")
    assert result.exit_code == 2 and "dgail[lerobot]" in result.output
    assert not (tmp_path / "x").exists()


def _lerobot_video_backend() -> str:
    """LeRobot's own default decoder, torchcodec, where it loads (it needs system FFmpeg
    libraries and a torch it was built for); else its PyAV backend (torchvision < 0.24)."""
    try:
        from torchcodec.decoders import VideoDecoder  # noqa: F401
    except Exception:
        return "pyav"
    return "torchcodec"


@pytest.fixture(scope="module")
def camera_h5(tmp_path_factory):
    from dgail.recording.experts import RecordConfig, record_demos

    config = RecordConfig(task="push", n=4, n_envs=2, workers=0, cameras=("default",),
                          image_size=(24, 32))
    return record_demos(config, tmp_path_factory.mktemp("cam") / "push-cam.h5")


@needs_lerobot
def test_lerobot_export_carries_the_frames_as_video_that_lerobot_decodes(camera_h5, tmp_path,
                                                                         cli):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = tmp_path / "push_cam_lerobot"
    result = cli("demos", "export", camera_h5, "--to", "lerobot", out)
    assert result.exit_code == 0, result.output
    assert cli("demos", "validate", out).exit_code == 0
    dataset = LeRobotDataset("dgail/push", root=out, video_backend=_lerobot_video_backend())
    assert "observation.images.default" in dataset.meta.video_keys

    def error(a, b):
        return np.abs(a.astype(np.float64) - b.astype(np.float64)).mean()

    for episode, t in ((0, 0), (2, 30), (3, 49)):
        start = int(dataset.meta.episodes[episode]["dataset_from_index"])
        item = dataset[start + t]
        image = (item["observation.images.default"].permute(1, 2, 0).numpy() * 255).round()
        stored = load_frames(camera_h5, episode, "default")
        assert error(image, stored[t]) < 8  # the same image, within codec loss
        ours = load_frames(out, episode, "default")  # our pyarrow + PyAV reader
        assert ours.shape == (50, 24, 32, 3) and error(ours[t], stored[t]) < 8
    # and back to HDF5: every frame re-rendered from seed and actions, the last one too
    back = tmp_path / "back.h5"
    assert cli("demos", "export", out, "--to", "hdf5", back, "--workers", "0").exit_code == 0
    assert load_demos(back).cameras == {"default": (24, 32)}
    for episode in range(4):
        np.testing.assert_array_equal(load_frames(back, episode, "default"),
                                      load_frames(camera_h5, episode, "default"))


def test_a_lerobot_directory_exports_back_to_an_equal_hdf5_file(tmp_path, cli):
    out = tmp_path / "back.h5"
    result = cli("demos", "export", FIXTURE, "--to", "hdf5", out, "--workers", "0")
    assert result.exit_code == 0, result.output
    assert cli("demos", "validate", out).exit_code == 0
    assert_same(read_demos(out), load_demos(FIXTURE))
    assert cli("demos", "export", FIXTURE, "--to", "hdf5", out).exit_code == 2  # no overwrite
