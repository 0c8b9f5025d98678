"""A real (tiny) expert training through the CLI: run directory, resume, kill-and-resume."""

import json
import os
import signal
import sys

import pytest

from dgail.checkpoints import read_checkpoint
from helpers import metrics_rows, without_wall
from waiting import run_ok, start_logged, wait_for

TINY = ["--cycles", "2", "--n-envs", "2", "--rollouts", "1", "--updates", "3",
        "--batch-size", "64", "--test-episodes", "2", "--buffer-episodes", "100"]


def test_two_cycle_run_writes_a_valid_run_directory_and_resumes(tmp_path, cli):
    run = tmp_path / "run"
    result = cli("expert", "train", "--env", "push", "--epochs", "1", *TINY, "--run-dir", run)
    assert result.exit_code == 0, result.output
    config = json.loads((run / "config.json").read_text())
    assert config["loop"]["task"] == "push" and config["loop"]["cycles_per_epoch"] == 2
    assert "expert train" in config["command"]
    (row,) = metrics_rows(run)
    assert row["epoch"] == "0" and int(row["episodes"]) == 4 and int(row["env_steps"]) == 200
    for key in ("eval/success_rate", "train/loss/critic", "train/loss/actor", "time/wall_s"):
        assert key in row
    assert 0.0 <= float(row["inputs/clipped_share"]) <= 1.0
    assert list((run / "tb").glob("events.out.tfevents.*"))
    _, meta = read_checkpoint(run / "checkpoints" / "last.safetensors")
    assert meta["epoch"] == 1 and meta["task"] == "push"

    result = cli("expert", "train", "--epochs", "2", "--resume", run)
    assert result.exit_code == 0, result.output
    assert [r["epoch"] for r in metrics_rows(run)] == ["0", "1"]
    assert metrics_rows(run)[1]["episodes"] == "8"

    # resuming continues exactly where a straight run would have gone
    straight = tmp_path / "straight"
    assert cli("expert", "train", "--epochs", "2", *TINY, "--run-dir", straight).exit_code == 0
    assert without_wall(metrics_rows(straight)) == without_wall(metrics_rows(run))


def test_existing_run_directory_is_not_overwritten(tmp_path, cli):
    run = tmp_path / "run"
    assert cli("expert", "train", "--epochs", "1", *TINY, "--run-dir", run).exit_code == 0
    before = (run / "metrics.csv").read_text()
    result = cli("expert", "train", "--epochs", "1", *TINY, "--run-dir", run)
    assert result.exit_code == 2 and "--resume" in result.output
    assert (run / "metrics.csv").read_text() == before


@pytest.mark.slow
def test_sigkill_mid_run_then_resume_loses_and_duplicates_nothing(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "dgail", "expert", "train", "--epochs", "6", *TINY,
           "--run-dir", str(run)]
    log = tmp_path / "stderr.txt"
    proc = start_logged(cmd, log)
    wait_for(lambda: (run / "metrics.csv").exists() and len(metrics_rows(run)) >= 2, proc,
             "two epochs in metrics.csv", log=log)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    done = len(metrics_rows(run))
    assert 2 <= done < 6
    run_ok([sys.executable, "-m", "dgail", "expert", "train", "--epochs", "6", "--resume",
            str(run)])
    assert [int(r["epoch"]) for r in metrics_rows(run)] == list(range(6))
    episodes = [int(r["episodes"]) for r in metrics_rows(run)]
    assert episodes == [4 * (i + 1) for i in range(6)]


def test_report_writes_figure_table_and_csv(tmp_path, cli):
    run = tmp_path / "run"
    assert cli("expert", "train", "--epochs", "2", *TINY, "--run-dir", run).exit_code == 0
    out = tmp_path / "report"
    result = cli("report", run, "--out", out)
    assert result.exit_code == 0, result.output
    png = (out / "fig4_success_push.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    table = (out / "milestones.md").read_text()
    assert "| expert s0 | 2 | not reached |" in table
    assert len((out / "curves.csv").read_text().splitlines()) == 3
    result = cli("report", tmp_path / "nowhere", "--out", out)
    assert result.exit_code == 2 and "neither a run directory" in result.output


def test_fork_continues_a_copy_with_the_changed_learning_rates(tmp_path, cli):
    run, fork = tmp_path / "run", tmp_path / "fork"
    assert cli("expert", "train", "--epochs", "1", *TINY, "--run-dir", run).exit_code == 0
    source_files = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    result = cli("fork", run, fork, "--lr-actor", "0", "--lr-critic", "0", "--epochs", "2",
                 "--snapshot-every", "1")
    assert result.exit_code == 0, result.output
    assert f"expert train --resume {fork}" in " ".join(result.output.split())
    config = json.loads((fork / "config.json").read_text())
    assert config["loop"]["ddpg"]["lr_actor"] == 0 and config["loop"]["epochs"] == 2
    assert config["forked_from"]["epoch"] == 1 and config["forked_from"]["run"] == str(run)
    before, _ = read_checkpoint(fork / "checkpoints" / "last.safetensors")

    assert cli("expert", "train", "--resume", fork).exit_code == 0
    assert [r["epoch"] for r in metrics_rows(fork)] == ["0", "1"]
    after, meta = read_checkpoint(fork / "checkpoints" / "last.safetensors")
    # a zero learning rate really replaced the saved one: the updates moved no weight
    weights = [k for k in before if k.startswith(("module/actor/", "module/critic/"))]
    assert len(weights) == 16
    for key in weights:
        assert (before[key] == after[key]).all(), key
    assert meta["optimizers"]["actor"]["param_groups"][0]["lr"] == 0
    # snapshots were switched on by the fork: only the epoch trained after it has one
    assert sorted(p.name for p in (fork / "checkpoints").glob("epoch-*")) == [
        "epoch-0001.safetensors"]
    snap, snap_meta = read_checkpoint(fork / "checkpoints" / "epoch-0001.safetensors")
    assert snap_meta["measured"]["epoch"] == 1 and (
        snap["module/actor/net.0.weight"] == after["module/actor/net.0.weight"]).all()
    result = cli("eval", fork, "--checkpoint", "epoch-1", "--episodes", "2", "--workers", "0")
    assert result.exit_code == 0, result.output
    result = cli("eval", fork, "--checkpoint", "7", "--episodes", "2")
    assert result.exit_code == 2 and "snapshots: epoch-0001" in result.output
    result = cli("eval", fork, "--checkpoint", "newest", "--episodes", "2")
    assert result.exit_code == 2 and "best, last or epoch-N" in result.output
    # the source run is untouched
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == source_files

    result = cli("fork", run, fork)
    assert result.exit_code == 2 and "not empty" in result.output
    result = cli("fork", run, tmp_path / "f2", "--epochs", "1")
    assert result.exit_code == 2 and "starts at epoch 1" in result.output


def test_until_success_stops_the_expert_and_says_why(tmp_path, cli, monkeypatch):
    """`dgail expert train --until-success T --patience 1` ends after the first epoch whose
    monitor EWMA is >= T and records why in config.json (how a weaker expert is kept cheaply)."""
    from dgail.loop import Trainer

    scores = iter([0.0, 1.0, 1.0, 1.0])
    real = Trainer.evaluate
    monkeypatch.setattr(Trainer, "evaluate",
                        lambda self: {**real(self), "eval/success_rate": next(scores)})
    run = tmp_path / "weak"
    result = cli("expert", "train", "--epochs", "4", *TINY, "--until-success", "0.05",
                 "--patience", "1", "--run-dir", run)
    assert result.exit_code == 0, result.output
    assert len(metrics_rows(run)) == 2  # epoch 0's EWMA is 0, epoch 1's is 0.1
    config = json.loads((run / "config.json").read_text())
    assert config["stopped"]["epoch"] == 1 and config["loop"]["until_success"] == 0.05


def test_the_recorded_command_reads_dgail_however_the_program_was_started():
    """config.json's `command` is what to type again: `dgail SUBCOMMAND ...`, also when the run
    was started as `python -m dgail`."""
    import typer
    from typer.testing import CliRunner

    from dgail_cli.app import invoked_command

    app, demos = typer.Typer(), typer.Typer()
    app.add_typer(demos, name="demos")
    seen = []

    @demos.command("record")
    def record(ctx: typer.Context, n: int = 3, fast: bool = False, out: str = None):
        seen.append(invoked_command(ctx))

    for prog in ("dgail", "python -m dgail", "/venv/bin/python -m dgail"):
        result = CliRunner().invoke(app, ["demos", "record", "--n", "5", "--fast"], prog_name=prog)
        assert result.exit_code == 0, result.output
    assert seen == ["dgail demos record --n 5 --fast"] * 3
