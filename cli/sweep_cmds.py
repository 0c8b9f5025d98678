"""`dgail sweep`: a grid of training runs, locally or on a Ray cluster; re-running skips what is
done and resumes what was interrupted."""

from __future__ import annotations

import itertools
import os
from pathlib import Path
from typing import Optional

import typer

from dgail_cli.app import app, console, user_errors


def _list(text: Optional[str], cast=str):
    return [cast(x) for x in text.split(",") if x.strip()] if text else None


@app.command("sweep", context_settings={"allow_extra_args": True,
                                        "ignore_unknown_options": True})
@user_errors
def sweep(
    ctx: typer.Context,
    grid: Optional[str] = typer.Option(
        None, help="ablation (Tables 1-2: zeta2 x zeta3 for dgail), seeds (Exp. III: dgail, "
                   "ddpg-gail, ddpg-her x 4 seeds), methods (the paper's five) or demos "
                   "(Exp. IV: bc, dgail, ddpgfd x 10-10000 demos)."),
    preset: Optional[str] = typer.Option(
        None, help="The `dgail train --preset` of every job (paper, paper-plus). A grid's name here "
                   "selects that grid, as --grid does."),
    methods: Optional[str] = typer.Option(None, help="Comma-separated methods."),
    tasks: str = typer.Option("push", help="Comma-separated tasks."),
    seeds: Optional[str] = typer.Option(None, help="Comma-separated seeds (default 0)."),
    zeta2: Optional[str] = typer.Option(None, help="Comma-separated zeta2 values (dgail)."),
    zeta3: Optional[str] = typer.Option(None, help="Comma-separated zeta3 values (dgail)."),
    num_demos: Optional[str] = typer.Option(
        None, "--num-demos", help="Comma-separated numbers of demonstrations (the first N "
                                  "episodes; methods that learn from demonstrations)."),
    heldout: int = typer.Option(0, help="After each job, evaluate its last checkpoint on this "
                                        "many held-out tasks (0: no evaluation)."),
    epochs: int = typer.Option(30),
    demos: Optional[Path] = typer.Option(
        None, help="Demonstrations for the methods that need them (default: the builtin "
                   "expert's, recorded once per task and cached)."),
    out: Path = typer.Option(Path("runs/sweep"), help="Root of the jobs' run directories."),
    parallel: int = typer.Option(max(1, (os.cpu_count() or 2) // 2),
                                 help="Jobs at once (local) or Ray CPUs for a local Ray."),
    ray: bool = typer.Option(False, "--ray", help="One Ray task per run."),
    address: Optional[str] = typer.Option(None, help="Ray cluster address (implies --ray)."),
    dry_run: bool = typer.Option(False, "--dry-run", help="List the jobs and their state only."),
):
    """Run a grid of `dgail train` jobs. Options after `--` go to every job's `dgail train`."""
    from rich.table import Table

    from dgail.data import load_demos
    from dgail.errors import DgailError
    from dgail.sweep import GRIDS, job_state, make_grid, run_sweep
    from dgail.resolve import builtin_demos
    from dgail_cli.progress import RecordProgress
    from dgail.methods import get_method
    from dgail.presets import PRESETS

    if preset in GRIDS:  # the grids' first spelling
        if grid is not None:
            raise DgailError(f"--preset {preset} names a grid: give it with --grid, not "
                             f"beside --grid {grid}")
        grid, preset = preset, None
    if preset is not None and preset not in PRESETS:
        raise DgailError(f"unknown preset {preset!r}: training presets are {', '.join(PRESETS)}"
                         f"; grids (--grid) are {', '.join(GRIDS)}")
    if grid is not None and grid not in GRIDS:
        raise DgailError(f"unknown grid {grid!r}; choose one of {', '.join(GRIDS)}")
    base = GRIDS.get(grid, {}) if grid else {}
    method_list = _list(methods) or base.get("methods") or ["dgail"]
    task_list = _list(tasks) or ["push"]
    seed_list = _list(seeds, int) or base.get("seeds") or [0]
    zetas = base.get("zetas")
    if zeta2 or zeta3:
        zetas = list(itertools.product(_list(zeta2, float) or [20.0], _list(zeta3, float) or [1.0]))
    counts = _list(num_demos, int) or base.get("num_demos")
    jobs = make_grid(method_list, task_list, seed_list, zetas, counts, preset)

    demo_paths: dict[str, str] = {}
    if any(get_method(j.method).needs_demos for j in jobs) and not dry_run:
        for task in task_list:
            if demos is not None:
                load_demos(demos, task=task)  # checked once here, not in every job
                # absolute, so each run's config.json finds it from anywhere (--resume)
                demo_paths[task] = str(demos.resolve() if demos.exists() else demos)
            else:
                demo_paths[task] = str(builtin_demos(
                    task, None, console.print, lambda n: RecordProgress(console, n)))

    table = Table(title=f"sweep: {len(jobs)} jobs, {epochs} epochs each, in {out}")
    for col in ("job", "state"):
        table.add_column(col)
    for job in jobs:
        table.add_row(job.name, job_state(job, out, epochs))
    console.print(table)
    if dry_run:
        return

    def report(outcome):
        style = {"done": "green", "skipped": "dim", "failed": "red"}[outcome.state]
        where = f"  (log: {outcome.log})" if outcome.state == "failed" else ""
        console.print(f"[{style}]{outcome.state:8s}[/{style}] {outcome.job.name}{where}")

    with console.status(f"running {len(jobs)} jobs ({'ray' if ray or address else 'local'})"):
        outcomes = run_sweep(jobs, out, epochs, demo_paths, extra=list(ctx.args),
                             parallel=parallel, ray=ray or address is not None,
                             ray_address=address, on_event=report, heldout=heldout)
    failed = [o for o in outcomes if o.state == "failed"]
    console.print(f"{len(outcomes) - len(failed)} of {len(outcomes)} jobs complete in {out}")
    if failed:
        raise typer.Exit(1)
