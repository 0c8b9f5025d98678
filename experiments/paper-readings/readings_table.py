"""Rows of RESULTS' "The paper's open readings" tables from run directories.

    python experiments/paper-readings/readings_table.py RUN [RUN ...] \
        [--checkpoint last|best|epoch-N]

Per run: epochs run; success / EWMA on the monitor tasks at epochs 10, 20, 30, 40; the mean
success over epochs 21-30 and 21-40 and the mean success at any step over 21-40; D's accuracy and
the IM loss in the last epoch run (epochs counted from 1, as RESULTS counts them); and a checkpoint
on the 500 held-out tasks (`dgail eval RUN --checkpoint C --episodes 500`) with its outcome
breakdown (success at any step, failures that met the goal and left it, the failures' median final
distance). The checkpoint: --checkpoint's, else `last` where it was evaluated, else the latest
evaluated snapshot (epoch-N, N 0-based as the snapshot files name it). An epoch not run yet is
left blank."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from dgail.errors import DgailError
from dgail.evaluation import heldout_json_path
from dgail.runs import RunDir, read_json


def epoch_mean(rows: list[dict], key: str, first: int, last: int) -> str:
    """Mean of `key` over epochs first..last (1-based, as RESULTS counts them); blank unless all
    of them were run."""
    values = [float(r[key]) for r in rows[first - 1:last] if r.get(key) not in (None, "")]
    return f"{sum(values) / len(values):.3f}" if len(values) == last - first + 1 else ""


def evaluated_snapshots(run: Path) -> list[int]:
    """The snapshot epochs (0-based) evaluated on the 500 held-out tasks (seed 0), in order."""
    found = (re.fullmatch(r"heldout-epoch-(\d+)-n500-s0\.json", p.name)
             for p in (run / "eval").glob("heldout-epoch-*-n500-s0.json"))
    return sorted(int(m.group(1)) for m in found if m)


def heldout_doc(run: Path, checkpoint: str | None = None) -> dict | None:
    """A checkpoint's evaluation on the 500 held-out tasks (seed 0), or None: `checkpoint`'s, or
    (None) `last`'s where it exists, else the latest evaluated snapshot's."""
    if checkpoint is None:
        if heldout_json_path(run, "last", 500, 0).is_file():
            checkpoint = "last"
        elif snapshots := evaluated_snapshots(run):
            checkpoint = f"epoch-{snapshots[-1]}"
        else:
            return None
    path = heldout_json_path(run, checkpoint, 500, 0)
    return read_json(path) if path.is_file() else None


def _heldout(run: Path, checkpoint: str | None = None) -> str:
    doc = heldout_doc(run, checkpoint)
    if doc is None:
        return "not evaluated" + (f" at {checkpoint}" if checkpoint else "")
    text = (f"{100 * doc['success_rate']:.1f} % (epoch {doc['checkpoint_epoch']}), any step "
            f"{100 * doc['ever_success_rate']:.1f} %")
    out = doc.get("outcomes")
    if not out:  # evaluations written before the outcome breakdown existed
        return text
    return (f"{text}, {out['lost_after_success']} of {out['failures']} failures met the goal and "
            f"left it, {out['final_distance_cm_median_of_failures']:.1f} cm")


def row(run: Path, checkpoint: str | None = None) -> str:
    rows = RunDir.open(run).metrics()
    at = []
    for epoch in (10, 20, 30, 40):
        r = rows[epoch - 1] if epoch <= len(rows) else None  # epoch k: the k-th row
        at.append(f"{float(r['eval/success_rate']):.2f} / {float(r['eval/success_ewma']):.3f}"
                  if r else "")
    last = rows[-1] if rows else {}
    cells = [run.name, str(len(rows)), *at, epoch_mean(rows, "eval/success_rate", 21, 30),
             epoch_mean(rows, "eval/success_rate", 21, 40),
             epoch_mean(rows, "eval/ever_success_rate", 21, 40),
             f"{float(last['train/disc/accuracy']):.4f}" if last.get("train/disc/accuracy") else "",
             f"{float(last['train/loss/im']):.0f}" if last.get("train/loss/im") else "",
             _heldout(run, checkpoint)]
    return "| " + " | ".join(cells) + " |"


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, metavar="RUN")
    parser.add_argument("--checkpoint", help="last, best or epoch-N (default: last, else the "
                        "latest evaluated snapshot)")
    args = parser.parse_args()
    if args.checkpoint is not None and not re.fullmatch(r"last|best|epoch-\d+", args.checkpoint):
        parser.error(f"--checkpoint must be last, best or epoch-N, not {args.checkpoint!r}")
    for run in args.runs:
        try:
            print(row(run, args.checkpoint))
        except DgailError as exc:
            parser.error(str(exc))
