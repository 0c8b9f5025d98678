"""The runner of the paper's experiments at its configuration: which runs it lists, what it
counts as done, partial or to do, and the 50-epoch stage of the zeta ablation."""

import importlib.util
import json
import sys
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
    assert len(names) == len(set(names)) == 44
    assert [r.group for r in runs][:4] == ["1-seeds"] * 4
    zeta = [r for r in runs if r.group == "3-zeta"]
    assert len(zeta) == 20 and all(r.mse and r.stage_epochs == 50 for r in zeta)
    z = next(r for r in zeta if r.name == "dgail-push-paper-plus-z2-0-z3-1-s0")
    args = z.train_args(50)
    assert args[args.index("--zeta2") + 1] == "0" and args[args.index("--epochs") + 1] == "50"
    assert z.demos == "push-clean-n10000-s0.h5"
    sgail = next(r for r in runs if r.method == "sgail")
    assert "--compile" not in sgail.train_args(100) and sgail.demos.endswith("n1000-s0.h5")
    her = next(r for r in runs if r.method == "ddpg-her")
    assert her.demos is None


def test_status_done_partial_todo_and_the_zeta_stage(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "DEST", tmp_path / "repository-copy")
    runs = runner.runs()
    seed2 = runs[0]
    fake_run(tmp_path, seed2.name, 100, ["heldout-last-n500-s0.json"])
    # trained, one of its two held-out evaluations missing: still work to do
    assert runner.status_of(seed2, tmp_path, runs)[0] == "partial"
    (tmp_path / "runs" / seed2.name / "eval" / "heldout-last-n500-s1.json").write_text("{}")
    assert runner.status_of(seed2, tmp_path, runs) == ("done", 100, 100)
    zeta = [r for r in runs if r.group == "3-zeta"]
    assert runner.status_of(zeta[0], tmp_path, runs) == ("to do", 0, 50)
    for r in zeta[:-1]:
        fake_run(tmp_path, r.name, 50)
    assert runner.stage(zeta[0], tmp_path, runs) == 50  # one of the group is not at 50 yet
    fake_run(tmp_path, zeta[-1].name, 50)
    assert runner.stage(zeta[0], tmp_path, runs) == 100  # all at 50: on to 100
    assert runner.epoch_seconds(tmp_path / "runs" / zeta[0].name) == 60.0


def test_the_epoch_the_ewma_stays_above_95_from():
    assert runner.first_sustained([0.5, 0.96, 0.94, 0.95, 0.97]) == 4
    assert runner.first_sustained([0.96, 0.97]) == 1
    assert runner.first_sustained([0.96, 0.9]) is None


def test_the_table_says_never_for_a_finished_run_below_95(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "DEST", tmp_path / "repository-copy")
    runs = runner.runs()
    seed2 = runs[0]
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
    seed2, seed3 = runs[0], runs[2]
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
    name = runner.runs()[0].name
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
