"""experiments/paper-readings/readings_table.py, the hand-run script behind RESULTS'
open-readings rows, on a run directory written here: which held-out evaluation it reads, and its
errors."""

import csv
import subprocess
import sys
from pathlib import Path

import helpers
from helpers import ROOT

SCRIPT = ROOT / "experiments" / "paper-readings" / "readings_table.py"
KEYS = ["epoch", "eval/success_rate", "eval/success_ewma", "eval/ever_success_rate",
        "train/disc/accuracy", "train/loss/im"]


def table(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT)


def cells(out) -> list[str]:
    assert out.returncode == 0, out.stderr
    return [c.strip() for c in out.stdout.strip().strip("|").split("|")]


def heldout_cell(out) -> str:
    return cells(out)[-1]


def make_run(path: Path, epochs: int) -> Path:
    path.mkdir()
    (path / "config.json").write_text("{}")
    with open(path / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(KEYS)
        for e in range(epochs):
            w.writerow([e, 0.5, 0.25, 0.6, 0.99, 100 + e])
    (path / "eval").mkdir()
    return path


def write_heldout(run: Path, checkpoint: str, epoch: int, success: float):
    doc = {"checkpoint_epoch": epoch, "success_rate": success, "ever_success_rate": success,
           "outcomes": {"failures": 7, "lost_after_success": 2,
                        "final_distance_cm_median_of_failures": 6.31}}
    helpers.write_heldout(run, doc, checkpoint)


def test_it_reads_the_latest_snapshot_then_last_then_the_one_asked_for(tmp_path):
    run = make_run(tmp_path / "dgail-push-x-s0", 30)
    assert heldout_cell(table(run)) == "not evaluated"
    write_heldout(run, "epoch-9", 10, 0.5)
    write_heldout(run, "epoch-19", 20, 0.75)
    out = table(run)
    row = cells(out)
    assert row[:2] == ["dgail-push-x-s0", "30"] and row[-3:-1] == ["0.9900", "129"]
    # the latest snapshot (epoch-19 after epoch-9, by number), with its outcome breakdown
    assert heldout_cell(out) == ("75.0 % (epoch 20), any step 75.0 %, 2 of 7 failures met the "
                                 "goal and left it, 6.3 cm")
    assert heldout_cell(table(run, "--checkpoint", "epoch-9")).startswith("50.0 % (epoch 10)")
    assert heldout_cell(table(run, "--checkpoint", "epoch-3")) == "not evaluated at epoch-3"
    write_heldout(run, "last", 30, 0.875)  # `last` evaluated: it wins over the snapshots
    assert heldout_cell(table(run)).startswith("87.5 % (epoch 30)")


def test_bad_arguments_exit_2_naming_what_is_wrong(tmp_path):
    run = make_run(tmp_path / "run", 3)
    bad = table(run, "--checkpoint", "final")
    assert bad.returncode == 2 and "last, best or epoch-N, not 'final'" in bad.stderr
    missing = table(tmp_path)
    assert missing.returncode == 2 and f"{tmp_path}: not a run directory" in missing.stderr
