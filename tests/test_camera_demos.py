"""Camera frames in demonstrations: recorded beside the states (HDF5), resumable, validated.
(Their LeRobot export, decoded by the official package: tests/test_lerobot.py.)"""

import shutil

import numpy as np
import pytest

from dgail.data import load_demos, load_frames, validate_demos
from dgail.recording.experts import RecordConfig, record_demos
from dgail.render import render_episodes

SIZE = (24, 32)


def camera_config():
    return RecordConfig(task="push", n=4, n_envs=2, workers=0, cameras=("default",),
                        image_size=SIZE)


@pytest.fixture(scope="module")
def camera_h5(tmp_path_factory):
    return record_demos(camera_config(), tmp_path_factory.mktemp("cam") / "push-cam.h5")


def test_frames_are_stored_with_the_states_and_are_the_replayed_episodes(camera_h5):
    demos = load_demos(camera_h5)
    assert demos.cameras == {"default": SIZE}
    frames = load_frames(camera_h5, 1, "default")
    assert frames.shape == (51, *SIZE, 3) and frames.dtype == np.uint8
    replayed = render_episodes("push", demos.seeds[1:2], demos.actions[1:2],
                               demos.observations[1:2], size=SIZE)["default"][0]
    np.testing.assert_array_equal(frames, replayed)  # the dataset is the trajectory it claims
    assert validate_demos(camera_h5) == []
    with pytest.raises(Exception, match="no frames of camera 'nope'"):
        load_frames(camera_h5, 0, "nope")


def test_a_state_only_file_has_no_frames(demo_file):
    assert load_demos(demo_file).cameras == {}
    with pytest.raises(Exception, match="none, a state-only file"):
        load_frames(demo_file, 0, "default")


def test_an_interrupted_camera_recording_resumes_to_the_same_file(camera_h5, tmp_path):
    out = tmp_path / "resumed.h5"

    def stop_after_first_batch(kept, tried, ok):
        if kept >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        record_demos(camera_config(), out, on_batch=stop_after_first_batch)
    assert not out.exists() and list((tmp_path / "resumed.h5.parts").glob("*.image.*.npy"))
    record_demos(camera_config(), out, resume=True)
    for episode in range(4):
        np.testing.assert_array_equal(load_frames(out, episode, "default"),
                                      load_frames(camera_h5, episode, "default"))


def test_validate_reports_frames_of_the_wrong_shape(camera_h5, tmp_path, cli):
    import h5py

    bad = tmp_path / "bad.h5"
    shutil.copy(camera_h5, bad)
    with h5py.File(bad, "a") as f:
        del f["data/demo_2/images/default"]
        f.create_dataset("data/demo_2/images/default", data=np.zeros((50, *SIZE, 3), np.uint8))
    result = cli("demos", "validate", bad)
    assert result.exit_code == 2
    assert "'data/demo_2/images/default' has shape (50, 24, 32, 3), expected (51, 24, 32, 3)" \
        in result.output
