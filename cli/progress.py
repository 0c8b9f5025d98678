"""Rich progress for the epoch loop: a bar over cycles with the latest success rate."""

from __future__ import annotations

import contextlib

from rich.console import Console
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                           TimeRemainingColumn)

from dgail.loop import Callbacks


@contextlib.contextmanager
def epoch_progress(console: Console, cycles_per_epoch: int, label: str):
    progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("{task.fields[status]}"), TimeElapsedColumn(),
                        TimeRemainingColumn(), console=console, transient=False)
    state = {}

    def on_start(start_epoch: int, epochs: int):
        state["bar"] = progress.add_task(label, total=epochs * cycles_per_epoch,
                                         completed=start_epoch * cycles_per_epoch,
                                         status=f"epoch {start_epoch}/{epochs}")

    def on_cycle(epoch: int, cycle: int):
        progress.advance(state["bar"])

    def on_epoch(row: dict):
        status = (f"epoch {row['epoch'] + 1} success {row['eval/success_rate']:.2f} "
                  f"(ewma {row['eval/success_ewma']:.2f})")
        progress.update(state["bar"], status=status)
        progress.console.print(f"epoch {row['epoch']:>4}  episodes {row['episodes']:>7}  "
                               f"success {row['eval/success_rate']:.3f}  "
                               f"ewma {row['eval/success_ewma']:.3f}  "
                               f"wall {row['time/wall_s']:.0f}s", highlight=False)

    def on_pretrain(step: int, steps: int):
        if "pretrain" not in state:
            state["pretrain"] = progress.add_task("pretraining (BC on demos)", total=steps,
                                                  status="")
        progress.update(state["pretrain"], completed=step)

    with progress:
        yield Callbacks(on_start=on_start, on_cycle=on_cycle, on_epoch=on_epoch,
                        on_pretrain=on_pretrain)


class RecordProgress:
    """A bar over kept episodes with episodes/s and the running success rate; it starts on the
    first report, i.e. after the recorder has checked its inputs (so errors print cleanly)."""

    def __init__(self, console: Console, total: int):
        self.total = total
        self.progress = Progress(TextColumn("[bold]recording"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[status]}"), TimeElapsedColumn(),
                                 console=console)
        self.bar = None
        self.t0 = None

    def __call__(self, kept: int, attempted: int, successes: int) -> None:
        import time

        now = time.perf_counter()
        if self.bar is None:
            self.progress.start()
            self.bar = self.progress.add_task("record", total=self.total, status="")
            self.t0 = (now, attempted)
        t0, a0 = self.t0
        rate = (attempted - a0) / (now - t0) if now > t0 else 0.0
        success = successes / attempted if attempted else 0.0
        self.progress.update(self.bar, completed=min(kept, self.total),
                             status=f"{rate:5.1f} episodes/s  success {100 * success:.1f} %")

    def stop(self) -> None:
        self.progress.stop()


def print_run_summary(console: Console, run, rows: list[dict]) -> None:
    """One line after a training command: where the run is and how it ended."""
    last = rows[-1] if rows else {}
    console.print(f"run directory: {run.path}  (epochs {len(rows)}, last success "
                  f"{last.get('eval/success_rate', 'n/a')})")
    stopped = run.config().get("stopped")
    if stopped:
        console.print(f"stopped after epoch {stopped['epoch']} of {stopped['of_epochs']}: "
                      f"{stopped['reason']}; `dgail train --resume {run.path} --epochs N` "
                      f"trains on to N")
