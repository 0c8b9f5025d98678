"""scripts/readings_table.py, the hand-run script behind RESULTS' open-readings rows, on a copy of
a committed run: which held-out evaluation it reads, and its errors."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "docs/results/paper-preset/readings/dgail-pick-and-place-paper-relative-demos10k-logit-s1"


def table(*args):
    return subprocess.run([sys.executable, str(ROOT / "scripts/readings_table.py"), *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT)


def test_it_reads_the_latest_snapshot_then_last_then_the_one_asked_for(tmp_path):
    run = tmp_path / RUN.name
    shutil.copytree(RUN, run)
    out = table(run)
    assert out.returncode == 0, out.stderr
    cells = [c.strip() for c in out.stdout.strip().strip("|").split("|")]
    assert cells[0] == RUN.name and cells[1] == "80"  # 80 epochs in its metrics.csv
    assert cells[-1].startswith("99.2 % (epoch 80)")  # the latest snapshot: epoch-79
    assert table(run, "--checkpoint", "epoch-49").stdout.split("|")[-2].strip().startswith(
        "98.8 % (epoch 50)")
    assert "not evaluated at epoch-3" in table(run, "--checkpoint", "epoch-3").stdout
    last = run / "eval/heldout-last-n500-s0.json"  # `last` evaluated: it wins over snapshots
    last.write_text((run / "eval/heldout-epoch-49-n500-s0.json").read_text())
    assert "98.8 % (epoch 50)" in table(run).stdout
    for name in run.glob("eval/*.json"):
        name.unlink()
    assert table(run).stdout.split("|")[-2].strip() == "not evaluated"


def test_bad_arguments_exit_2_naming_what_is_wrong(tmp_path):
    bad = table(RUN, "--checkpoint", "final")
    assert bad.returncode == 2 and "last, best or epoch-N, not 'final'" in bad.stderr
    missing = table(tmp_path)
    assert missing.returncode == 2 and f"{tmp_path}: not a run directory" in missing.stderr
