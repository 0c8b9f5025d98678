"""`dgail sweep` (local and through a local Ray instance), `dgail eval --mse` and `dgail report`."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from dgail.evaluation import outcome_breakdown, success_stats, trajectory_mse_cm2
from dgail.report import Curve, imitation_table, milestone_table, read_imitation_evals
from dgail.sweep import ablation_grid, make_grid

from helpers import metrics_rows, write_heldout

TINY_TRAIN = ["--", "--cycles", "1", "--n-envs", "2", "--updates", "2", "--batch-size", "16",
              "--test-episodes", "2", "--workers", "0", "--buffer-episodes", "20",
              "--pretrain-steps", "20"]


def test_completion_time_counts_a_hand_made_trajectory():
    is_success = np.zeros((3, 50))
    is_success[0, 9:] = 1      # first success at step 10, kept
    is_success[1, 29:31] = 1   # first success at step 30, lost again
    stats = success_stats(is_success)  # episode 2 never succeeds: counts as 50
    assert stats["completion_time"] == pytest.approx((10 + 30 + 50) / 3)
    assert stats["success_rate"] == pytest.approx(1 / 3)
    assert stats["mean_steps_to_success"] == pytest.approx(20)


def test_outcome_breakdown_counts_failures_lost_goals_and_start_distances():
    goal = np.zeros((4, 51, 3))
    block = np.zeros((4, 51, 3))
    block[:, 0, 0] = [0.05, 0.15, 0.25, 0.35]  # start 5, 15, 25 and 35 cm from the goal
    block[:, 1:, 0] = np.array([0.0, 0.08, 0.02, 0.10])[:, None]  # where each block then stays
    block[2, -1, 0] = 0.07                      # episode 2 met the goal and left it at the end
    is_success = (np.linalg.norm(block[:, 1:] - goal[:, 1:], axis=-1) < 0.05).astype(float)
    o = outcome_breakdown(block, goal, is_success)
    assert o["failures"] == 3 and o["lost_after_success"] == 1
    assert o["final_distance_cm_median"] == pytest.approx(7.5)
    assert o["final_distance_cm_median_of_failures"] == pytest.approx(8.0)
    assert [(b["episodes"], b["success_rate"]) for b in o["by_start_distance"]] == [
        (1, 1.0), (1, 0.0), (1, 0.0), (1, 0.0)]
    assert o["by_start_distance"][-1]["to_cm"] is None


def test_trajectory_mse_is_squared_distance_in_cm2_averaged_over_steps():
    demo = np.zeros((1, 51, 3))
    policy = demo.copy()
    policy[0, 1:, 0] = 0.01  # 1 cm off in x at every step after the reset
    policy[0, 1:26, 1] = 0.02  # and 2 cm off in y for the first 25 steps
    assert trajectory_mse_cm2(policy, demo)[0] == pytest.approx(1 + 4 * 25 / 50)


def test_milestones_give_the_first_epoch_per_epoch_and_smoothed():
    success = np.array([0.0, 0.96, 0.5] + [1.0] * 30)
    n = len(success)
    curve = Curve(label="m s0", run=None, epochs=np.arange(n), episodes=100 * np.arange(1, n + 1),
                  wall_s=60.0 * np.arange(1, n + 1), success=success, demo_success=None)
    # EWMA (beta 0.9, started at epoch 1's value): 0, 0.096, 0.1364, then 1 - 0.8636 * 0.9^k
    # after k epochs of 1.0, >= 0.95 first at k = 28, i.e. epoch 3 + 28 = 31
    ewma = curve.ewma()
    assert ewma[2] == pytest.approx(0.1364)
    assert ewma[29] < 0.95 <= ewma[30]
    row = milestone_table([curve]).splitlines()[2]
    assert row == "| m s0 | 33 | 2 | 31 | 1.00 | " + f"{ewma[-1]:.3f}" + " | 1.000 | 33.0 |"
    assert curve.tail_mean(32) == pytest.approx((0.96 + 0.5 + 30) / 32)


def test_report_keeps_the_newest_imitation_result_of_a_checkpoint(tmp_path):
    """A run evaluated at epoch 40, resumed to 100 and evaluated again: its 'last' row is the
    epoch-100 result, not the mean of both."""
    (tmp_path / "eval").mkdir()
    def write(name, ckpt, epoch, mse):
        doc = {"policy": f"run/checkpoints/{ckpt}.safetensors", "checkpoint_epoch": epoch,
               "demos": "d.h5", "mse_cm2": mse, "mse_cm2_median": mse, "completion_time": 10.0,
               "success_rate": 0.5}
        (tmp_path / "eval" / name).write_text(json.dumps(doc))
    write("mse-d-n500-last-e100.json", "last", 100, 1.0)   # sorts before the older file
    write("mse-d-n500-last.json", "last", 40, 9.0)
    write("mse-d-n500.json", "best", 31, 4.0)
    evals = read_imitation_evals(tmp_path)
    assert sorted((Path(e["policy"]).stem, e["checkpoint_epoch"]) for e in evals) == [
        ("best", 31), ("last", 100)]
    info = type("Info", (), {"task": "push", "setting": "ddpgfd"})()
    md, _ = imitation_table([(info, e) for e in evals])
    assert "| push | ddpgfd | last | 100 | 1 | 1.000 |" in md


def test_ablation_grid_is_the_papers():
    grid = ablation_grid()
    assert (20.0, 1.0) in grid and len(grid) == 7 + 5 - 1
    jobs = make_grid(["dgail", "ddpg-her"], ["push"], [0, 1], grid)
    assert len(jobs) == 11 * 2 + 2  # zetas only apply to dgail


def test_mse_is_zero_for_a_policy_against_its_own_demos(tmp_path, cli):
    demos = tmp_path / "expert.h5"
    assert cli("demos", "record", "--env", "push", "--n", "4", "--out", demos,
               "--workers", "0").exit_code == 0
    out = tmp_path / "mse.json"
    result = cli("eval", "builtin:expert-push", "--demos", demos, "--mse", "--episodes", "4",
                 "--workers", "0", "--json", out)
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert doc["mse_cm2"] < 1e-6 and doc["episodes"] == 4  # float32 rounding of batched matmuls
    assert doc["mse_cm2_median"] < 1e-6
    assert doc["completion_time"] == doc["demo_completion_time"]
    result = cli("eval", "builtin:expert-push", "--mse", "--episodes", "4")
    assert result.exit_code == 2 and "--demos" in result.output


@pytest.mark.slow
def test_sweep_runs_locally_and_on_ray_skips_done_jobs_and_report_writes_everything(
        tmp_path, demo_file, cli):
    root = tmp_path / "sweep"
    args = ["sweep", "--methods", "dgail", "--seeds", "0,1", "--epochs", "1", "--demos",
            demo_file, "--out", root]
    result = cli(*args, "--parallel", "2", *TINY_TRAIN)
    assert result.exit_code == 0, result.output
    runs = [root / "dgail" / "push" / f"default-s{s}" for s in (0, 1)]
    assert [len(metrics_rows(r)) for r in runs] == [1, 1]
    # a second call finds them complete; a larger --epochs resumes them, through Ray
    result = cli(*args, *TINY_TRAIN)
    assert result.exit_code == 0 and result.output.count("skipped") == 2
    ray_args = [a if a != "1" or i != args.index("--epochs") + 1 else "2"
                for i, a in enumerate(args)]
    result = cli(*ray_args, "--ray", "--parallel", "2")
    assert result.exit_code == 0, result.output
    assert [len(metrics_rows(r)) for r in runs] == [2, 2]
    assert "--resume" in (root / "logs" / "dgail_push_default-s0.log").read_text()

    for run in runs:
        assert cli("eval", run, "--demos", demo_file, "--mse", "--episodes", "3",
                   "--workers", "0").exit_code == 0
        assert list((run / "eval").glob("mse-*.json"))
    # the last checkpoint's imitation is kept apart from the best one's
    result = cli("eval", runs[0], "--checkpoint", "last", "--demos", demo_file, "--mse",
                 "--episodes", "3", "--workers", "0")
    assert result.exit_code == 0, result.output
    assert len(list((runs[0] / "eval").glob("mse-*-n3*.json"))) == 2
    assert cli("eval", runs[0], "--checkpoint", "newest").exit_code == 2
    out = tmp_path / "report"
    result = cli("report", root, "--out", out)
    assert result.exit_code == 0, result.output
    # six demonstrations: dgail's few-demonstration defaults (log-odds reward, relative inputs,
    # quarter-turned demonstrations)
    seeds_fig = "fig67_seeds_push_dgail_relative_log-odds_turned-c4_z2-20_z3-1.png"
    for name in ("fig4_success_push.png", seeds_fig, "fig5_trajectories_push.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG", name
    table = (out / "imitation.md").read_text()
    label = r"dgail relative log-odds turned-c4 z2=20 z3=1"
    assert re.search(rf"\| push \| {label} \| best \| [12](, 2)? \| 2 \|", table), table
    assert "| push | dgail relative log-odds turned-c4 z2=20 z3=1 | last | 2 | 1 |" in table
    assert len((out / "curves.csv").read_text().splitlines()) == 1 + 2 * 2


def test_report_tells_runs_apart_by_the_options_they_differ_in(tmp_path):
    """Runs of one method and seed that differ in an option are settings, not seeds of one."""
    from dgail.configs import to_dict
    from dgail.methods import build_config
    from dgail.report import find_runs
    from dgail.runs import RunDir

    options = {"base-s0": {}, "base-s1": {"seed": 1}, "relabel-s0": {"demo_relabel": 0.5},
               "slow-d-s0": {"disc_lr": 2e-4}, "fast-s0": {"compile_updates": True},
               "old-s2": {"seed": 2}, "sat-s0": {"log_eps": 1e-8},
               "mu-s0": {"disc_gen_action": "policy"}}
    for name, opts in options.items():
        config = {"method": "dgail", **to_dict(build_config(
            "dgail", "push", opts, demos="/somewhere/push.h5", preset="paper"))}
        if name.startswith("old"):  # written before the two readings' options existed
            del config["disc_gen_action"], config["disc"]["log_eps"]
        run = RunDir.create(tmp_path / name, config, command=f"dgail train ({name})")
        run.append_metrics({"epoch": 0, "episodes": 150, "eval/success_rate": 0.5,
                            "time/wall_s": 1.0})
    settings = {i.path.name: (i.setting, i.seed) for i in find_runs([tmp_path])}
    base = settings["base-s0"][0]
    assert settings["base-s1"] == (base, 1)  # another seed of the same setting
    assert settings["fast-s0"] == (base, 0)  # compiled updates: the same setting
    assert settings["relabel-s0"][0] == f"{base} demo_relabel=0.5"
    assert settings["slow-d-s0"][0] == f"{base} disc.lr=0.0002"
    # a config without an option counts at its default (the behaviour from before the option):
    # still a seed of the base setting, and the runs that set the option are told apart from it
    assert settings["old-s2"] == (base, 2)
    assert settings["sat-s0"][0] == f"{base} disc.log_eps=1e-08"
    assert settings["mu-s0"][0] == f"{base} disc_gen_action=policy"


def test_experiment_iv_draws_each_method_at_its_defaults_for_each_number_of_demos(tmp_path):
    """A run is on the '<method> (its defaults)' line when its config is what `dgail train
    --method M --num-demos N` builds today (seed, epochs and the bf16 choice aside); a config
    from before an option existed counts at that option's old default."""
    from dgail.configs import to_dict
    from dgail.methods import build_config
    from dgail.report import at_method_defaults, demos_points, demos_table, find_runs
    from dgail.runs import RunDir

    def config(n, **opts):
        cfg = build_config("bc", "push", {"num_demos": n, **opts}, demos="/x/push.h5", n_demos=n)
        return {"method": "bc", **to_dict(cfg)}

    assert at_method_defaults(config(25)) and at_method_defaults(config(1000))
    assert at_method_defaults(config(25, seed=3, epochs=7))
    assert at_method_defaults({**config(25), "demos": "/elsewhere/push.h5"})
    assert not at_method_defaults(config(25, demo_rotate="none"))    # default below 1000: c4
    assert not at_method_defaults(config(1000, demo_rotate="c4"))    # and none from 1000 on
    old = config(25)
    del old["demo_rotate"]  # written before turning existed: it did not turn
    assert not at_method_defaults(old)
    dgail = {"method": "dgail", **to_dict(build_config("dgail", "push", {"num_demos": 25},
                                                       n_demos=25))}
    assert at_method_defaults(dgail)
    bf16 = {**dgail, "loop": {**dgail["loop"], "ddpg": {**dgail["loop"]["ddpg"],
                                                        "matmul_dtype": "bfloat16"}}}
    assert at_method_defaults(bf16)
    assert not at_method_defaults({**dgail, "disc": {**dgail["disc"], "reward_form": "d"}})
    assert not at_method_defaults({"method": "dgail", **to_dict(build_config(
        "dgail", "push", {}, preset="paper"))})

    runs = {"d25-s0": config(25), "d25-s1": config(25, seed=1), "flat25-s0":
            config(25, demo_rotate="none"), "d1000-s0": config(1000)}
    success = {"d25-s0": 0.5, "d25-s1": 0.3, "flat25-s0": 0.2, "d1000-s0": 0.9}
    for name, cfg in runs.items():
        run = RunDir.create(tmp_path / name, cfg, command="dgail train")
        write_heldout(run.path, {"episodes": 500, "success_rate": success[name],
                                 "checkpoint_epoch": 10})
    points = demos_points(find_runs([tmp_path / n for n in runs]))
    assert {n: sorted(v[0] for v in vals)
            for n, vals in points[("push", "bc (its defaults)")].items()} == {
        25: [0.3, 0.5], 1000: [0.9]}
    assert [v[0] for v in points[("push", "bc relative")][25]] == [0.2]
    rows = demos_table(points).splitlines()
    assert rows[2] == "| push | bc (its defaults) | 25 | 2 | 10 | 40.0 % | 30.0 % | 50.0 % |"


def test_experiment_iv_figure_labels_points_with_their_epochs_only_where_a_line_mixes_them():
    """A line whose points were trained for different epochs says so at each point (a 6-epoch
    point beside a 40-epoch one is not the same measurement); a line of equal epochs does not."""
    from dgail.report import epochs_text, point_epoch_labels

    assert epochs_text([(0.5, 6), (0.4, 20)]) == "6-20"
    assert epochs_text([(0.5, None)]) == "?"
    mixed = {10: [(0.08, 6), (0.08, 6)], 100: [(0.94, 40), (0.97, 40)], 1000: [(0.1, 6)]}
    assert point_epoch_labels(mixed) == {10: "6 ep", 100: "40 ep", 1000: "6 ep"}
    assert point_epoch_labels({10: [(0.2, 10)], 25: [(0.5, 10), (0.4, 10)]}) == {}


def test_a_figure_with_many_runs_puts_its_legend_below_the_axes_and_grows_to_keep_them():
    """Up to LEGEND_INSIDE entries of short labels the legend sits inside the axes; beyond, or
    with a few long labels (settings told apart by their options), it goes below in columns (one
    for long labels) and the figure grows, so the axes are not squeezed by the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from dgail.report import LEGEND_INSIDE, place_legend

    long = "dgail paper k=1.5 z2=20 z3=1 n=1000 disc_gen_action=demo-states run"
    for n, name, ncol in ((3, "run", 0), (LEGEND_INSIDE + 1, "run", 2), (41, "run", 3),
                          (2, long, 0), (6, long, 1)):
        fig, ax = plt.subplots(figsize=(7, 4.2))
        for i in range(n):
            ax.plot([0, 1], [i, i], label=f"{name} {i}")
        assert place_legend(ax, fig) == ncol
        legend = ax.get_legend()
        assert len(legend.get_texts()) == n and legend._ncols == max(ncol, 1)
        assert (fig.get_size_inches()[1] == 4.2) == (ncol == 0)
        fig.tight_layout()
        assert ax.get_position().height * fig.get_size_inches()[1] > 2.5  # inches of plot left
        plt.close(fig)


def test_experiment_v_tabulates_success_per_kind_of_demonstrations(tmp_path, cli):
    """Runs at their defaults on the same N but from different demonstration files: demos.md
    keeps each file's line apart, demos_quality.md has a row per file (with the success of the
    episodes learned from) and a column per method, and a grouped-bar figure is written."""
    from dgail.configs import to_dict
    from dgail.data.hdf5 import write_demos
    from dgail.envs import VecEnv, rollout, task_seeds
    from dgail.methods import build_config
    from dgail.runs import RunDir

    with VecEnv("push", 3, workers=0) as venv:
        episodes = rollout(venv, lambda o, g: np.zeros((len(o), 4), np.float32),
                           task_seeds("record", 0, 3))
    attrs = {"task": "push", "env_id": "FetchPush-v4"}
    still = write_demos(tmp_path / "still.h5", episodes, attrs)
    episodes["is_success"][:2, 10:] = 1.0  # a demonstrator done at step 11 in 2 of 3 episodes
    good = write_demos(tmp_path / "good.h5", episodes, attrs)
    scores = {("bc", still, 0): 0.1, ("bc", still, 1): 0.3, ("bc", good, 0): 0.6,
              ("dgail", good, 0): 0.9}
    for (method, demos, seed), success in scores.items():
        cfg = build_config(method, "push", {"num_demos": 3, "seed": seed}, demos=str(demos),
                           n_demos=3)
        run = RunDir.create(tmp_path / "runs" / f"{method}-{demos.stem}-s{seed}",
                            {"method": method, "num_demos": 3, **to_dict(cfg)}, command="x")
        run.append_metrics({"epoch": 0, "episodes": 100, "eval/success_rate": success,
                            "time/wall_s": 1.0})
        write_heldout(run.path, {"episodes": 500, "success_rate": success, "checkpoint_epoch": 0})
    out = tmp_path / "report"
    result = cli("report", tmp_path / "runs", "--out", out)
    assert result.exit_code == 0, result.output
    assert (out / "fig_demos_quality_push_n3.png").read_bytes()[:4] == b"\x89PNG"
    assert "| still.h5 | 0 % |" in result.output  # the table is printed too
    rows = (out / "demos_quality.md").read_text().splitlines()
    assert rows[2] == "| demonstrations | their success | bc | dgail |"
    assert rows[4] == "| good.h5 | 67 % | 60.0 % (60.0-60.0, 1 seed) | 90.0 % (90.0-90.0, 1 seed) |"
    assert rows[5] == "| still.h5 | 0 % | 20.0 % (10.0-30.0, 2 seeds) | - |"
    demos_md = (out / "demos.md").read_text()
    assert "| push | bc (its defaults) on still.h5 | 3 | 2 |" in demos_md
    assert "| push | bc (its defaults) on good.h5 | 3 | 1 |" in demos_md


def test_a_run_that_stopped_early_counts_as_done_and_is_not_resumed(tmp_path, cli):
    from dgail.sweep import Job, job_argv, job_state

    job = Job("dgail", "push", 0, num_demos=100)
    run = job.run_dir(tmp_path)
    run.mkdir(parents=True)
    (run / "metrics.csv").write_text("epoch,eval/success_ewma\n0,0.96\n1,0.97\n2,0.98\n")
    config = {"method": "dgail", "loop": {"epochs": 40}}
    (run / "config.json").write_text(json.dumps(config))
    assert job_state(job, tmp_path, 40) == "partial"
    assert job_argv(job, tmp_path, 40, {"push": "d.h5"})[:2] == ["train", "--resume"]
    config["stopped"] = {"epoch": 2, "epochs_run": 3, "of_epochs": 40, "reason": "EWMA >= 0.95"}
    (run / "config.json").write_text(json.dumps(config))
    assert job_state(job, tmp_path, 40) == "done"
    result = cli("sweep", "--methods", "dgail", "--num-demos", "100", "--epochs", "40",
                 "--demos", "d.h5", "--out", tmp_path, "--dry-run")
    assert result.exit_code == 0, result.output
    assert re.search(r"dgail/push/n100-s0\s*│\s*done", result.output), result.output
    (run / "config.json").write_text("{not json")
    with pytest.raises(Exception, match="config.json: not valid JSON"):
        job_state(job, tmp_path, 40)
