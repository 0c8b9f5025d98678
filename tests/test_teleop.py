"""`dgail demos teleop` in a real headless browser (Debian's chromium through Selenium): the page
needs its token, key presses record a full episode, Finish writes a valid file whose actions
replay from its seed to its observations; and the recording's crash safety, without a browser."""

import os
import re
import select
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from dgail.data import load_demos, validate_demos
from dgail.envs import make_env
from dgail.teleop.controls import STEP
from dgail.teleop.recording import TeleopRecording

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(out, port, *extra):
    proc = subprocess.Popen([sys.executable, "-m", "dgail", "demos", "teleop", "--out", str(out),
                             "--port", str(port), "--size", "240", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    deadline, seen = time.monotonic() + 120, ""
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 1.0)
        if ready:
            line = proc.stdout.readline()
            seen += line
            match = re.search(r"(http://\S+token=\S+)", line)
            if match:
                while time.monotonic() < deadline:  # printed just before the server listens
                    try:
                        status(match.group(1).split("?")[0])
                        return proc, match.group(1)
                    except urllib.error.URLError:
                        time.sleep(0.2)
        if proc.poll() is not None:
            break
    stop(proc)
    raise AssertionError(f"the teleop server did not print its URL within 120 s:\n{seen}")


def stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)


def status(url):
    try:
        with urllib.request.urlopen(url, timeout=30) as response:
            return response.status
    except urllib.error.HTTPError as exc:
        return exc.code


@pytest.fixture
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1000,760",
                "--disable-dev-shm-usage"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    yield driver
    driver.quit()


def wait_for(driver, attribute, value, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if driver.find_element("tag name", "body").get_attribute(f"data-{attribute}") == value:
            return
        time.sleep(0.2)
    raise AssertionError(f"the page's {attribute} did not become {value!r} in {timeout} s "
                         f"(it is {driver.find_element('tag name', 'body').get_attribute('data-' + attribute)!r}; "
                         f"message: {driver.find_element('id', 'msg').text!r})")


def test_the_page_needs_its_token_and_records_an_episode_from_key_presses(tmp_path, browser):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    out = tmp_path / "mine.h5"
    proc, url = start_server(out, free_port())
    try:
        base = url.split("?")[0]
        assert status(base) == 403 and status(base + "?token=wrong") == 403
        assert status(base.rstrip("/") + "/state") == 403
        req = urllib.request.Request(base.rstrip("/") + "/control/x+", method="POST")
        assert status(req) == 403  # nothing stepped without the token
        browser.get(url)
        assert browser.title == "dgail teleop"
        wait_for(browser, "step", "0")
        presses = ([Keys.ARROW_RIGHT] * 12 + [Keys.ARROW_UP] * 6 + ["w"] * 3 + [" "] +
                   [Keys.ARROW_LEFT, Keys.ARROW_DOWN, "s", "."] * 7)[:50]
        chain = ActionChains(browser)
        for key in presses[:25]:  # held and pressed together: still one step per press
            chain.send_keys(key)
        chain.perform()
        ActionChains(browser).key_down(Keys.ARROW_UP).key_down(Keys.ARROW_RIGHT).key_up(
            Keys.ARROW_RIGHT).key_up(Keys.ARROW_UP).perform()
        for key in presses[27:]:
            ActionChains(browser).send_keys(key).perform()
        wait_for(browser, "step", "50")
        browser.find_element("tag name", "body").send_keys(Keys.ARROW_LEFT)  # past the end
        browser.save_screenshot(str(tmp_path / "page.png"))
        browser.find_element("tag name", "body").send_keys("k")
        wait_for(browser, "kept", "1")
        browser.find_element("id", "finish").click()
        wait_for(browser, "finished", "yes")
        proc.wait(timeout=60)  # Finish ends the server
    finally:
        stop(proc)
    assert validate_demos(out) == []
    demos = load_demos(out)
    assert demos.n_episodes == 1 and demos.actions.shape == (1, 50, 4)
    assert demos.attrs["expert"]["name"] == "human"
    moves = demos.actions[0, :, :3]
    assert set(np.unique(np.abs(moves))) <= {0.0, STEP} and (np.abs(moves) > 0).sum(-1).max() == 1
    assert np.abs(demos.actions).max() <= 1.0
    assert (np.abs(moves[:12, 0] - STEP) < 1e-6).all()  # the first presses were x+
    env = make_env("push")  # the actions replayed from the seed give the observations
    obs, _ = env.reset(seed=int(demos.seeds[0]))
    for t, action in enumerate(demos.actions[0]):
        np.testing.assert_allclose(obs["observation"], demos.observations[0, t], atol=1e-5)
        obs, *_ = env.step(action)
    np.testing.assert_allclose(obs["observation"], demos.observations[0, -1], atol=1e-5)
    env.close()


def test_kept_episodes_survive_a_crash_and_resume_continues(tmp_path):
    out = tmp_path / "mine.h5"
    from dgail.errors import DgailError

    recording = TeleopRecording("push", out, size=64)
    with pytest.raises(DgailError, match="0 of 50 steps"):
        recording.keep()
    for _ in range(50):
        recording.control("x+")
    recording.keep()
    for _ in range(20):  # an episode in progress when the server dies
        recording.control("y-")
    recording.close()  # the server killed: no finish
    assert not out.exists()
    resumed = TeleopRecording("push", out, size=64, resume=True)
    assert resumed.kept == 1 and resumed.step_count == 0
    assert resumed.task_seed != int(load_seed_of_first(out))
    with pytest.raises(DgailError, match="of 50 steps"):
        resumed.keep()  # an incomplete episode is never written
    resumed.redo()
    for _ in range(50):
        resumed.control("wait")
    resumed.keep()
    resumed.finish()
    demos = load_demos(out)
    assert demos.n_episodes == 2 and len(set(demos.seeds.tolist())) == 2
    assert not (tmp_path / "mine.h5.parts").exists()
    with pytest.raises(DgailError, match="exists"):
        TeleopRecording("push", out, size=64)  # the written file is not overwritten


def load_seed_of_first(out):
    parts = sorted((out.parent / (out.name + ".parts")).glob("batch_*.npz"))
    with np.load(parts[0]) as data:
        return data["seed"][0]


def test_camera_frames_are_stored_with_each_kept_episode(tmp_path):
    from dgail.data import load_frames

    out = tmp_path / "cam.h5"
    recording = TeleopRecording("push", out, size=64, cameras=("default",), image_size=(32, 32))
    for control in ["x+"] * 25 + ["gripper"] + ["y-"] * 24:
        recording.control(control)
    recording.keep()
    recording.finish()
    recording.close()
    assert validate_demos(out) == []
    frames = load_frames(out, 0, "default")
    assert frames.shape == (51, 32, 32, 3) and frames.dtype == np.uint8
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.1  # the arm moved
