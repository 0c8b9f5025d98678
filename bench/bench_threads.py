"""Two jobs on one machine: torch's thread policy alone and side by side (run by hand on an idle
machine; every figure is measured in this run).

    .venv/bin/python bench/bench_threads.py [--seconds 15]

Each job is a process running DDPG updates (3x256 actor and critic, batch 512, float32) on
random push-shaped batches for --seconds. It reports milliseconds per update over its last
two thirds, once the governor has settled. The policies:
- default: torch's threads as it starts them (one per core);
- one: 1 thread;
- passive: default threads with OMP_WAIT_POLICY=PASSIVE;
- governor: dgail.threads.ThreadGovernor, what `dgail train` does (--threads 0).
Cases: each policy alone; two jobs of the same policy at once; a job beside a 1-thread job
(as a training beside a `dgail eval`). The ratios are against the same policy alone and
against the default alone. The targets (issue: two jobs must not cripple each other) are:
two jobs at once each <= 2.2x its time alone, and the governor alone within 10 % of the
default alone.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

POLICIES = ("default", "one", "passive", "governor")


def worker(policy: str, seconds: float) -> None:
    import numpy as np
    import torch

    from dgail.envs import task_spec
    from dgail.offpolicy import DDPG, DDPGConfig
    from dgail.threads import ThreadGovernor

    if policy == "one":
        torch.set_num_threads(1)
    governor = ThreadGovernor() if policy == "governor" else None
    if governor is not None:
        governor.start()
    spec = task_spec("push")
    agent = DDPG(spec, DDPGConfig(matmul_dtype="float32"), seed=0)
    rng = np.random.default_rng(0)
    b = 512
    sample = {"obs": rng.standard_normal((b, spec.obs_dim)).astype(np.float32),
              "obs_next": rng.standard_normal((b, spec.obs_dim)).astype(np.float32),
              "goal": rng.standard_normal((b, spec.goal_dim)).astype(np.float32),
              "action": rng.uniform(-1, 1, (b, spec.action_dim)).astype(np.float32),
              "reward": -np.ones(b, np.float32)}
    times, threads = [], []
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        if governor is not None:
            governor.poll()
        t = time.perf_counter()
        agent.update(agent.to_batch(sample))
        times.append((t, time.perf_counter() - t))
        threads.append(torch.get_num_threads())
    settled = [dt for t, dt in times if t - start >= seconds / 3]
    tail = threads[len(threads) - len(settled):]
    print(json.dumps({"ms": 1000 * sum(settled) / len(settled),
                      "threads": sorted(set(tail))}))


def launch(policy: str, seconds: float) -> subprocess.Popen:
    env = dict(os.environ)
    env.pop("OMP_NUM_THREADS", None)
    if policy == "passive":
        env["OMP_WAIT_POLICY"] = "PASSIVE"
    else:
        env.pop("OMP_WAIT_POLICY", None)
    return subprocess.Popen([sys.executable, __file__, "--worker", policy, "--seconds",
                             str(seconds)], stdout=subprocess.PIPE, text=True, env=env)


def run_together(policies: list[str], seconds: float) -> list[dict]:
    procs = [launch(p, seconds) for p in policies]
    out = []
    for proc in procs:
        stdout, _ = proc.communicate()
        if proc.returncode:
            raise SystemExit(f"a worker failed (exit {proc.returncode})")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--worker", choices=POLICIES)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker, args.seconds)
        return
    from dgail.threads import machine_busy_s

    import torch

    print(f"{os.cpu_count()} cores; torch {torch.__version__}, {torch.get_num_threads()} "
          f"threads by default; {args.seconds:g} s per job")
    busy0, t0 = machine_busy_s(), time.monotonic()
    time.sleep(2.0)
    if busy0 is not None:
        print(f"load before the benchmark: {(machine_busy_s() - busy0) / (time.monotonic() - t0):.2f}"
              " cores busy (it should be ~0)")
    alone = {p: run_together([p], args.seconds)[0] for p in POLICIES}
    base = alone["default"]["ms"]
    print(f"\n{'case':44s} {'ms/update':>10s} {'threads':>8s} {'x alone':>8s} {'x default alone':>16s}")

    def show(case, res, own_alone):
        print(f"{case:44s} {res['ms']:10.1f} {','.join(map(str, res['threads'])):>8s} "
              f"{res['ms'] / own_alone:8.2f} {res['ms'] / base:16.2f}")

    for p in POLICIES:
        show(f"{p} alone", alone[p], alone[p]["ms"])
    for p in POLICIES:
        for i, res in enumerate(run_together([p, p], args.seconds)):
            show(f"two {p} jobs at once (job {i + 1})", res, alone[p]["ms"])
    for p in ("default", "governor"):
        res = run_together([p, "one"], args.seconds)[0]
        show(f"{p} beside a 1-thread job", res, alone[p]["ms"])


if __name__ == "__main__":
    main()
