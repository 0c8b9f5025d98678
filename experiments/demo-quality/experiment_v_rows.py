"""Rows of RESULTS' Experiment V detail table ("The dgail runs in detail") from run directories.

    python experiments/demo-quality/experiment_v_rows.py \
        ROOT/runs/<kind>/dgail/push/n100-s<seed> [...]

Per run: its kind of demonstrations and seed (from the dgail sweep layout
<kind>/<method>/<task>/n<N>-s<seed>); the monitor success of epoch 0 (after BC pretraining and
the first epoch); the mean monitor success over epochs 31-40 (blank unless all were run); D's
accuracy in the last epoch run; and the last checkpoint on the 500 held-out tasks: success, success
at any step, the failures that met the goal and left it, the failures' median final distance."""

from __future__ import annotations

import sys
from pathlib import Path

from dgail.runs import RunDir

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "paper-readings"))
from readings_table import epoch_mean, heldout_doc  # noqa: E402  experiments/paper-readings/


def row(run: Path) -> str:
    rows = RunDir(run).metrics()
    kind, seed = run.parents[2].name, run.name.rsplit("-s", 1)[-1]
    first = f"{float(rows[0]['eval/success_rate']):.2f}" if rows else ""
    accuracy = f"{float(rows[-1]['train/disc/accuracy']):.4f}" if rows else ""
    cells = [kind, seed, first, epoch_mean(rows, "eval/success_rate", 31, 40), accuracy]
    doc = heldout_doc(run)
    if doc is not None:
        out = doc.get("outcomes", {})
        cells += [f"{100 * doc['success_rate']:.1f} %", f"{100 * doc['ever_success_rate']:.1f} %",
                  f"{out.get('lost_after_success')} of {out.get('failures')}",
                  f"{out.get('final_distance_cm_median_of_failures', float('nan')):.1f} cm"]
    else:
        cells += [f"not evaluated ({len(rows)} of 40 epochs)", "", "", ""]
    return "| " + " | ".join(cells) + " |"


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        print(row(Path(arg)))
