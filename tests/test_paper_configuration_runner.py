"""The runner of the paper's experiments at its configuration: which runs it lists, what it
counts as done, partial or to do, how it plans by the clock, and what input it refuses."""

import importlib.util
import json
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import pytest

from helpers import ROOT

spec = importlib.util.spec_from_file_location(
    "paper_runner", ROOT / "experiments" / "paper-configuration" / "runner.py")
runner = sys.modules["paper_runner"] = importlib.util.module_from_spec(spec)
spec.loader.exec_module(runner)


def fake_run(root: Path, name: str, epochs: int, evals=()):
    run = root / "runs" / name
    (run / "eval").mkdir(parents=True)
    (run / "config.json").write_text("{}")
    rows = ["epoch,time/wall_s"] + [f"{i},{60.0 * (i + 1)}" for i in range(epochs)]
    (run / "metrics.csv").write_text("\n".join(rows) + "\n")
    for e in evals:
        (run / "eval" / e).write_text(json.dumps({"success_rate": 0.9}))


def test_the_issue_runs_in_order():
    runs = runner.runs()
    names = [r.name for r in runs]
    assert len(names) == len(set(names)) == 46
    zeta = [r for r in runs if r.group == "3-zeta"]
    assert runs[:22] == zeta  # Tables 1-2 first, push then pick-and-place
    assert all(r.mse and r.epochs == 50 for r in zeta)
    assert [r.name for r in zeta[:2]] == ["dgail-push-paper-plus-z2-20-z3-1-s0",  # the base cell
                                         "dgail-push-paper-plus-z2-0-z3-1-s0"]
    assert {r.task for r in zeta[:11]} == {"push"} and {r.task for r in zeta[11:]} == {
        "pick-and-place"}
    z = zeta[1]
    args = z.train_args(50)
    assert args[args.index("--zeta2") + 1] == "0" and args[args.index("--epochs") + 1] == "50"
    assert z.demos == "push-clean-n10000-s0.h5"
    sgail = next(r for r in runs if r.method == "sgail")
    assert "--compile" not in sgail.train_args(100) and sgail.demos.endswith("n1000-s0.h5")
    her = next(r for r in runs if r.method == "ddpg-her")
    assert her.demos is None
    # every run not already finished at 100 epochs fits one machine's life: dgail at most 50
    assert all(r.epochs <= 50 for r in runs if r.method in ("dgail", "ddpg-gail")
               and r.name not in ("dgail-push-paper-plus-s2", "dgail-push-paper-plus-s3",
                                  "dgail-pick-and-place-paper-plus-s2"))


def test_status_done_partial_todo(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "DEST", tmp_path / "repository-copy")
    runs = runner.runs()
    seed2 = next(r for r in runs if r.name == "dgail-push-paper-plus-s2")
    fake_run(tmp_path, seed2.name, 100, ["heldout-last-n500-s0.json"])
    # trained, one of its two held-out evaluations missing: still work to do
    assert runner.status_of(seed2, tmp_path, runs)[0] == "partial"
    (tmp_path / "runs" / seed2.name / "eval" / "heldout-last-n500-s1.json").write_text("{}")
    assert runner.status_of(seed2, tmp_path, runs) == ("done", 100, 100)
    zeta = [r for r in runs if r.group == "3-zeta"]
    assert runner.status_of(zeta[0], tmp_path, runs) == ("to do", 0, 50)
    fake_run(tmp_path, zeta[0].name, 20)
    assert runner.status_of(zeta[0], tmp_path, runs) == ("partial", 20, 50)
    assert runner.epoch_seconds(tmp_path / "runs" / zeta[0].name) == 60.0


def test_the_epoch_time_is_the_median_step(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    wall = [100, 160, 220, 2000, 2060, 2120]  # a half-hour pause after the third epoch
    (run / "metrics.csv").write_text("epoch,time/wall_s\n" + "".join(
        f"{i},{w}\n" for i, w in enumerate(wall)))
    assert runner.epoch_seconds(run) == 60


def test_a_run_starts_only_if_it_finishes_before_the_deadline(tmp_path, monkeypatch, capsys):
    """Planned at this machine's measured epoch time: a run of 50 epochs of 60 s (plus its
    evaluations) is not started with an hour left, and is with two."""
    monkeypatch.setattr(runner, "DEST", tmp_path / "repository-copy")
    runs = runner.runs()
    base = runs[0]
    fake_run(tmp_path, runs[1].name, 10)  # measured here: 60 s per dgail epoch
    (tmp_path / "demos").mkdir()
    (tmp_path / "demos" / base.demos).write_bytes(b"")
    measured = runner.measured_seconds(tmp_path, runs)
    assert measured == {"dgail": 60.0}
    assert runner.seconds_needed(base, tmp_path, measured) == 50 * 60 + runner.EVAL_SECONDS
    # another method, not measured here, is scaled by how this machine compares
    her = next(r for r in runs if r.method == "ddpg-her")
    assert runner.planned_epoch_seconds(her, tmp_path, measured) == pytest.approx(
        runner.SEC_PER_EPOCH["ddpg-her"] * 60 / runner.SEC_PER_EPOCH["dgail"])
    calls = []
    monkeypatch.setattr(runner, "do_run", lambda run, root, everything: calls.append(run.name))
    now = datetime.now()
    runner.run_all(tmp_path, [base.name], runner.parse_deadline(None, 1.0, now))
    assert calls == [] and f"not started: {base.name} needs ~1.1 h here" in capsys.readouterr().out
    runner.run_all(tmp_path, [base.name], runner.parse_deadline(None, 2.0, now))
    assert calls == [base.name]


def test_deadlines(monkeypatch):
    now = datetime(2026, 12, 25, 9, 0)
    assert runner.parse_deadline("10:30", None, now) == datetime(2026, 12, 25, 10, 30)
    assert runner.parse_deadline("2026-12-26T01:00", None, now) == datetime(2026, 12, 26, 1, 0)
    assert runner.parse_deadline(None, 1.5, now) == datetime(2026, 12, 25, 10, 30)
    assert runner.parse_deadline(None, None, now) is None
    for until, hours, says in [("08:59", None, "in the past"), ("9h", None, "expected HH:MM"),
                               (None, 0, "more than 0"), ("10:00", 1.0, "not both")]:
        with pytest.raises(ValueError, match=says):
            runner.parse_deadline(until, hours, now)


@pytest.mark.parametrize("argv, says", [
    (["run", "--until", "2020-01-01T00:00"], "in the past"),
    (["run", "no-such-run"], "unknown run(s): no-such-run"),
    (["run", "--hours", "-1"], "more than 0"),
])
def test_bad_input_exits_2_before_anything_runs(tmp_path, monkeypatch, capsys, argv, says):
    monkeypatch.setattr(runner, "run_all", lambda *a, **k: pytest.fail("ran"))
    monkeypatch.setattr(sys, "argv", ["runner.py", str(tmp_path), *argv])
    with pytest.raises(SystemExit) as exit_:
        runner.main()
    assert exit_.value.code == 2 and says in capsys.readouterr().err


def test_a_root_that_is_a_file_is_refused(tmp_path, capsys):
    root = tmp_path / "root"
    root.write_text("not a directory")
    result = subprocess.run([sys.executable, str(runner.__file__), str(root), "run"],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "a file, not a directory" in result.stderr
    assert root.read_text() == "not a directory"


def test_a_finished_run_is_synced_and_committed_alone(tmp_path, monkeypatch):
    """`run --commit`: the finished run's record is copied into the records' checkout and
    committed there by itself; a change staged beside it stays staged, not committed."""
    repo = tmp_path / "repo"
    dest = repo / "records"
    dest.mkdir(parents=True)
    git = lambda *a: subprocess.run(["git", *a], cwd=repo, check=True, capture_output=True,
                                    text=True).stdout
    git("init", "-q")
    git("config", "user.email", "t@t")
    git("config", "user.name", "t")
    (repo / "other.txt").write_text("work in progress")
    git("add", "other.txt")
    monkeypatch.setattr(runner, "DEST", dest)
    base = runner.runs()[0]
    fake_run(tmp_path, base.name, 50, ["heldout-last-n500-s0.json",
                                       f"mse-{base.demos.removesuffix('.h5')}-n500-last.json"])
    (tmp_path / "runs" / base.name / "policy.safetensors").write_bytes(b"weights")
    runner.sync(tmp_path, dest, [base.name], commit=True)
    assert (dest / base.name / "policy.safetensors").read_bytes() == b"weights"
    committed = git("show", "--name-only", "--format=%s", "HEAD").split()
    assert f"records/{base.name}/metrics.csv" in committed and "other.txt" not in committed
    assert "finished" in git("log", "-1", "--format=%s")
    assert "A  other.txt" in git("status", "--short")


def test_the_epoch_the_ewma_stays_above_95_from():
    assert runner.first_sustained([0.5, 0.96, 0.94, 0.95, 0.97]) == 4
    assert runner.first_sustained([0.96, 0.97]) == 1
    assert runner.first_sustained([0.96, 0.9]) is None


def test_the_table_says_never_for_a_finished_run_below_95(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "DEST", tmp_path / "repository-copy")
    runs = runner.runs()
    seed2 = next(r for r in runs if r.name == "dgail-push-paper-plus-s2")
    run = tmp_path / "runs" / seed2.name
    (run / "eval").mkdir(parents=True)
    ewma = [0.5 + 0.004 * i for i in range(100)]
    ewma[41] = 0.946
    ewma = [min(e, 0.94) if i != 41 else e for i, e in enumerate(ewma)]
    rows = ["epoch,eval/success_ewma"] + [f"{i},{e}" for i, e in enumerate(ewma)]
    (run / "metrics.csv").write_text("\n".join(rows) + "\n")
    (run / "eval" / "heldout-last-n500-s0.json").write_text(json.dumps({"success_rate": 0.958}))
    row = runner.table_rows(tmp_path, "1-seeds")[0]
    assert "100 / 100" in row and "never (highest 0.946, epoch 42)" in row and "95.8 %" in row
    (run / "metrics.csv").write_text("\n".join(rows[:51]) + "\n")  # half way: not yet
    assert "not yet" in runner.table_rows(tmp_path, "1-seeds")[0]


def test_the_repository_copy_counts_and_is_never_shortened(tmp_path, monkeypatch):
    """A run finished in the repository's copy is done on a fresh machine; a run restarted
    there from epoch 0 neither replaces a longer committed record on sync nor hides it from
    the table."""
    dest = tmp_path / "repository-copy"
    monkeypatch.setattr(runner, "DEST", dest)
    runs = runner.runs()
    seed2 = next(r for r in runs if r.name == "dgail-push-paper-plus-s2")
    seed3 = next(r for r in runs if r.name == "dgail-pick-and-place-paper-plus-s3")
    fake_run(dest.parent / "kept", seed2.name, 100,
             ["heldout-last-n500-s0.json", "heldout-last-n500-s1.json"])
    (dest.parent / "kept" / "runs").rename(dest)
    assert runner.status_of(seed2, tmp_path / "fresh", runs)[0] == "to do"  # no policy yet
    (dest / seed2.name / "policy.safetensors").write_bytes(b"")
    assert runner.status_of(seed2, tmp_path / "fresh", runs) == ("done", 100, 100)
    fake_run(dest.parent, seed3.name, 39)  # committed as it advanced, then the machine was lost
    (dest.parent / "runs" / seed3.name).rename(dest / seed3.name)
    root = tmp_path / "fresh"
    fake_run(root, seed3.name, 5)  # restarted from 0
    assert runner.source_of(seed3, root) == dest / seed3.name
    runner.sync(root, dest)
    assert runner.epochs_done(dest / seed3.name) == 39
    fake_run(tmp_path / "later", seed3.name, 40)
    runner.sync(tmp_path / "later", dest)
    assert runner.epochs_done(dest / seed3.name) == 40


def test_records_of_another_checkout_count_as_done(tmp_path, monkeypatch, capsys):
    """Run from a worktree at an older commit, `--records` points the runner at the main
    checkout's records: a run committed there since is done, not started again."""
    monkeypatch.setattr(runner, "DEST", tmp_path / "worktree-copy")
    records = tmp_path / "main-records"
    name = "dgail-push-paper-plus-s2"
    fake_run(tmp_path / "kept", name, 100,
             ["heldout-last-n500-s0.json", "heldout-last-n500-s1.json"])
    (tmp_path / "kept" / "runs").rename(records)
    (records / name / "policy.safetensors").write_bytes(b"")
    root = tmp_path / "root"
    root.mkdir()
    monkeypatch.setattr(sys, "argv", ["runner.py", str(root), "status"])
    runner.main()
    line = next(l for l in capsys.readouterr().out.splitlines() if l.startswith(name))
    assert line.split()[1:3] == ["to", "do"]  # the worktree's own copy does not have it
    monkeypatch.setattr(sys, "argv", ["runner.py", "--records", str(records), str(root), "status"])
    runner.main()
    line = next(l for l in capsys.readouterr().out.splitlines() if l.startswith(name))
    assert line.split()[1:3] == ["done", "100/100"]
    monkeypatch.setattr(sys, "argv", ["runner.py", "--records", str(tmp_path / "none"), str(root),
                                      "status"])
    with pytest.raises(SystemExit) as exit_:
        runner.main()
    assert exit_.value.code == 2 and "not a directory" in capsys.readouterr().err


def test_fig4_has_each_method_once_and_the_longest_seeds_of_dgail(tmp_path, monkeypatch):
    """Fig. 4 per task: dgail paper-plus from its seeds with the most epochs, every other method
    that has run (from ROOT or the records), drawn to a PNG."""
    import dgail.report.plots as plots

    dest, readings = tmp_path / "records", tmp_path / "paper-preset"
    monkeypatch.setattr(runner, "DEST", dest)
    monkeypatch.setattr(runner, "READINGS", readings)

    def curve_run(path: Path, epochs: int):
        path.mkdir(parents=True)
        (path / "config.json").write_text("{}")
        rows = ["epoch,episodes,eval/success_rate,time/wall_s"] + [
            f"{i},{100 * (i + 1)},{min(1.0, 0.02 * i)},{60.0 * (i + 1)}" for i in range(epochs)]
        (path / "metrics.csv").write_text("\n".join(rows) + "\n")

    for s in (0, 1):
        curve_run(readings / "readings" / f"dgail-push-paper-relative-demos10k-logit-noise0.1-s{s}",
                  100)
    curve_run(dest / "dgail-push-paper-plus-s2", 100)
    curve_run(tmp_path / "root" / "runs" / "dgail-push-paper-plus-s3", 30)  # still running
    curve_run(tmp_path / "root" / "runs" / "sgail-push-paper-s0", 40)
    curve_run(readings / "runs" / "ddpg-her-push-paper-k1.5-s0", 100)
    drawn = {}
    real = plots.plot_methods

    def spy(groups, out, title, **kw):
        drawn[out.name] = {k: [len(c.epochs) for c in v] for k, v in groups.items()}
        return real(groups, out, title, **kw)

    monkeypatch.setattr(plots, "plot_methods", spy)
    written = runner.fig4(tmp_path / "root", tmp_path / "out")
    assert all(p.stat().st_size > 10_000 for p in written)
    assert drawn["fig4_push.png"] == {"dgail --preset paper-plus": [100, 100, 100],
                                      "sgail --preset paper": [40],
                                      "ddpg-her --preset paper": [100]}
    assert "fig4_pick-and-place.png" not in drawn and len(written) == 1  # nothing ran there


def test_table_1_sets_the_papers_cell_beside_ours(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "DEST", tmp_path / "records")
    base = runner.runs()[0]
    run = tmp_path / "runs" / base.name
    (run / "eval").mkdir(parents=True)
    (run / "metrics.csv").write_text("epoch,eval/success_ewma\n0,0.5\n1,0.75\n")
    (run / "eval" / f"mse-{base.demos.removesuffix('.h5')}-n500-last.json").write_text(json.dumps(
        {"mse_cm2": 21.5, "mse_cm2_median": 6.25, "completion_time": 10.5, "success_rate": 0.97}))
    (run / "eval" / "heldout-last-n500-s0.json").write_text(json.dumps({"success_rate": 0.962}))
    rows = runner.zeta_table(tmp_path, "push")
    assert len(rows) == 2 + 11 and all(r.count("|") == 11 for r in rows)
    assert rows[2].startswith("| 50, 1 | 3.656 | not yet")  # zeta2 from 50 down, then zeta3
    assert rows[3] == ("| 20, 1 | 2.101 | 21.500 | 6.250 | 18.581 | 10.50 | 97.0 % | 96.2 % | "
                       "0.750 | 2 / 50 |")
    assert [r.split(" | ")[0] for r in rows[8:]] == ["| 0, 1", "| 20, 10", "| 20, 5", "| 20, 0.5",
                                                     "| 20, 0"]
