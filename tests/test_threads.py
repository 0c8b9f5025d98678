"""The thread governor (dgail.threads): what it measures, what it sets, and that a run's
numbers do not depend on the threads it ends up with."""

import json
import subprocess
import sys
import time

import pytest
import torch

from dgail.runs import RunDir
from dgail.threads import ThreadGovernor, tree_cpu_s

BUSY = "import time\nt = time.time()\nwhile time.time() - t < {s}: pass\n"


def test_threads_are_the_cores_left_at_least_one_at_most_the_start():
    gov = ThreadGovernor()
    gov.cores, gov.max_threads = 4, 4
    assert [gov.threads_for(x) for x in (0.0, 0.5, 0.7, 1.0, 2.2, 3.0, 7.5)] == [4, 4, 3, 3, 2,
                                                                                1, 1]
    gov.max_threads = 2  # OMP_NUM_THREADS=2 on 4 cores: never more than 2
    assert gov.threads_for(0.0) == 2 and gov.threads_for(3.0) == 1


def test_a_fixed_count_is_kept_and_restored():
    before = torch.get_num_threads()
    gov = ThreadGovernor(fixed=1)
    gov.start()
    gov.poll()
    assert torch.get_num_threads() == 1 and not gov.enabled
    gov.stop()
    assert torch.get_num_threads() == before


def test_descendants_count_as_this_process():
    start = tree_cpu_s()
    child = subprocess.Popen([sys.executable, "-c", BUSY.format(s=3.0)])
    time.sleep(2.0)
    during = tree_cpu_s()
    child.wait()
    assert during - start > 0.3  # the live child's CPU time is counted


def test_another_process_load_takes_threads_away():
    # a busy loop that is not this process's descendant (its parent shell exits at once)
    out = subprocess.run(["sh", "-c", f'{sys.executable} -c "{BUSY.format(s=6)}" '
                                      '>/dev/null 2>&1 & echo $!'],
                         capture_output=True, text=True, check=True)
    pid = int(out.stdout.strip())
    try:
        gov = ThreadGovernor(window_s=0.0)
        gov.start()
        gov.poll()
        time.sleep(2.0)
        gov.poll()
        assert gov.others >= 0.6, gov.others
        assert torch.get_num_threads() == gov.threads_for(gov.others)
        assert torch.get_num_threads() <= max(1, gov.cores - 1)
        gov.stop()
    finally:
        subprocess.run(["kill", str(pid)], check=False)


@pytest.mark.parametrize("method", ["dgail", "ddpgfd"])
def test_the_numbers_do_not_depend_on_the_thread_count(method, tmp_path, demo_file, cli):
    # batches large enough that torch splits the matrix products between threads
    flags = ["--method", method, "--demos", demo_file, "--epochs", "1", "--cycles", "2",
             "--n-envs", "2", "--test-episodes", "2", "--workers", "0", "--updates", "3",
             "--batch-size", "512", "--seed", "3"]
    flags += ["--pretrain-steps", "0"] if method == "dgail" else []
    rows = {}
    for threads in (1, 2):
        run = tmp_path / f"t{threads}"
        result = cli("train", *flags, "--threads", threads, "--run-dir", run)
        assert result.exit_code == 0, result.output
        assert json.loads((run / "config.json").read_text())["loop"]["threads"] == threads
        rows[threads] = [{k: v for k, v in r.items() if not k.startswith("time/")}
                         for r in RunDir.open(run).metrics()]
    assert rows[1] == rows[2]
