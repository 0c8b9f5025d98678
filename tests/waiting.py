"""Waiting on subprocesses in tests without hanging: a deadline and a clear failure."""

import os
import signal
import subprocess
import time

import pytest


def wait_for(condition, proc, what, timeout=600, log=None):
    """Poll `condition` until it holds. Fails with a message, never hangs: if `proc` exits
    first (with the tail of its stderr `log`), or after `timeout` seconds (killing its group)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None:
            tail = log.read_text()[-2000:] if log is not None and log.exists() else ""
            pytest.fail(f"the process exited with code {proc.returncode} before {what}\n{tail}")
        if time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=60)
            pytest.fail(f"no {what} after {timeout} s")
        time.sleep(0.05)


def start_logged(cmd, log):
    """Start `cmd` as the leader of its own process group (os.killpg reaches its workers too),
    its stdout discarded and its stderr written to the file `log` (for wait_for's failure
    message)."""
    with open(log, "w") as err:
        return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err,
                                start_new_session=True)


def run_ok(cmd, timeout=600):
    """Run `cmd` to completion (at most `timeout` s); a failure shows its stderr."""
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr[-2000:]
    return result
