"""`dgail train` (learn from demonstrations) and `dgail eval` (evaluate a trained policy)."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Optional

import typer

from dgail_cli.app import (app, console, invoked_command, print_eval_table, user_errors, video_help,
                     write_json_out, write_videos)

VIDEO = video_help()
from dgail_cli.progress import RecordProgress, epoch_progress, print_run_summary
from dgail.options import OPTIONS, panels


def _train_signature() -> inspect.Signature:
    """`dgail train`'s parameters, one per declaration of dgail.options (in its order and help
    panels), each help with the value that will be used (dgail.explain.option_help)."""
    from dgail.explain import option_help

    params = [inspect.Parameter("ctx", inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                annotation=typer.Context)]
    for o in OPTIONS:
        flags = [o.flag] if o.flag else []
        option = typer.Option(o.default, *flags, help=option_help(o), rich_help_panel=o.panel)
        params.append(inspect.Parameter(o.name, inspect.Parameter.KEYWORD_ONLY, default=option,
                                        annotation=o.type if o.default is not None
                                        else Optional[o.type]))
    return inspect.Signature(params)


def train(ctx: typer.Context, **given):
    """Learn a task: DGAIL from demonstrations (never the env's reward) or a baseline."""
    from dgail.methods import train as train_method
    from dgail.resolve import resolve_training

    out, run_dir, resume, explain = (given.pop(k) for k in ("out", "run_dir", "resume",
                                                            "explain"))
    plan = resolve_training(resume=resume, say=(lambda line: None) if explain else console.print,
                            on_record=lambda n: RecordProgress(console, n), **given)
    if explain:
        from dgail.explain import explain as explain_lines

        for line in explain_lines(plan):
            console.print(line, markup=False, highlight=False, soft_wrap=True)
        return
    method, config, demos = plan.method, plan.config, plan.demos
    cycles_per_epoch, task = config.loop.cycles_per_epoch, config.loop.task
    with epoch_progress(console, cycles_per_epoch, f"{method} {task}") as callbacks:
        run, rows = train_method(method, config, demos, out=out, run_dir=run_dir, resume=resume,
                                 callbacks=callbacks, command=invoked_command(ctx),
                                 demo_data=plan.demo_data)
    print_run_summary(console, run, rows)


train.__signature__ = _train_signature()
train.__annotations__ = {p.name: p.annotation for p in train.__signature__.parameters.values()}
train = app.command("train")(user_errors(train))


TRAIN_PANELS = panels()
"""`dgail train --help` in panels (dgail.options.PANELS): the dozen options most runs need
first, the readings of the paper that were measured and not kept last."""


@app.command("eval")
@user_errors
def evaluate(
    policy_arg: Optional[str] = typer.Argument(
        None, metavar="POLICY", help="A run directory, a checkpoint, or builtin:NAME."),
    policy: Optional[str] = typer.Option(None, "--policy", help="Same as POLICY."),
    episodes: int = typer.Option(100),
    seed: int = typer.Option(0, help="Selects the held-out task seeds (not with --mse)."),
    env: Optional[str] = typer.Option(None, "--env", help="Checked against the policy's task."),
    demos: Optional[Path] = typer.Option(
        None, help="With --mse: compare against these demonstrations, on their recorded tasks."),
    mse: bool = typer.Option(False, "--mse", help="Trajectory MSE (cm^2) and completion time "
                                                 "against --demos (paper 4.3.2)."),
    n_envs: int = typer.Option(20, "--n-envs"),
    workers: int = typer.Option(2),
    device: str = typer.Option(
        "cpu", "--device", help="cpu (default: the actor as numpy inside the env workers), "
                                "cuda[:N] (the actor with torch on that GPU, once per step for "
                                "all envs) or auto (a GPU when torch sees one). Recorded in the "
                                "JSON, with the versions used."),
    checkpoint: Optional[str] = typer.Option(
        None, "--checkpoint", help="Of a run directory: best (by monitor success; the default), "
                                   "last (where training ended) or epoch-N (a snapshot)."),
    json_out: Optional[Path] = typer.Option(
        None, "--json", help="Write the result as JSON (default for a run directory: "
                             "RUN/eval/heldout-<checkpoint>-n<episodes>-s<seed>.json, with --mse "
                             "RUN/eval/mse-<demos>-n<episodes>[-last].json)."),
    video: Optional[Path] = VIDEO["video"],
    video_episodes: int = VIDEO["video_episodes"],
    size: int = VIDEO["size"],
    camera: str = VIDEO["camera"],
):
    """Success rate of a trained policy on held-out tasks; with --mse, imitation quality; with
    --video, MP4s of its first tasks."""
    from dgail.device import resolve_device
    from dgail.errors import DgailError

    policy = policy or policy_arg
    if policy is None:
        raise DgailError("which policy? give a run directory, a checkpoint or builtin:NAME "
                         "(e.g. dgail eval --policy builtin:dgail-push)")
    device = resolve_device(device)  # before any work: a missing GPU is a one-line error
    run_dir = Path(policy) if Path(policy).is_dir() else None
    if checkpoint is not None:
        from dgail.checkpoints import resolve_policy_path

        policy = str(resolve_policy_path(policy, checkpoint))
    if video is not None:
        write_videos(policy, video, video_episodes, seed, env, size, camera)
    if not mse:
        if demos is not None:
            raise DgailError("--demos is used with --mse (trajectory comparison)")
        from dgail.evaluation import evaluate_checkpoint

        result = evaluate_checkpoint(policy, episodes, seed, task=env, n_envs=n_envs,
                                     workers=workers, device=device)
        print_eval_table(result, f"{result['task']} policy")
        if json_out is None and run_dir is not None:
            from dgail.evaluation import heldout_json_path

            json_out = heldout_json_path(run_dir, checkpoint, episodes, seed)
        write_json_out(result, json_out)
        return
    from dgail.data import load_demos
    from dgail.evaluation import imitation_metrics

    if demos is None:
        raise DgailError("--mse compares against demonstrations: give --demos FILE")
    data = load_demos(demos, task=env)
    result = imitation_metrics(policy, data, episodes, n_envs=n_envs, workers=workers,
                               device=device)
    print_imitation_table(result)
    if json_out is None and run_dir is not None:
        from dgail.evaluation import mse_json_path

        json_out = mse_json_path(run_dir, demos, result["episodes"], checkpoint, policy)
    write_json_out(result, json_out)


@app.command("fork")
@user_errors
def fork(
    ctx: typer.Context,
    source: Path = typer.Argument(..., help="Run directory to branch from (its last checkpoint)."),
    dest: Path = typer.Argument(..., help="New run directory."),
    epochs: Optional[int] = typer.Option(None, help="New total number of epochs."),
    lr_actor: Optional[float] = typer.Option(None, "--lr-actor"),
    lr_critic: Optional[float] = typer.Option(None, "--lr-critic"),
    updates: Optional[int] = typer.Option(None, help="Updates per cycle."),
    batch_size: Optional[int] = typer.Option(None, "--batch-size"),
    noise: Optional[float] = typer.Option(None, help="Gaussian exploration noise."),
    random_eps: Optional[float] = typer.Option(None, "--random-eps"),
    snapshot_every: Optional[int] = typer.Option(None, "--snapshot-every",
                                                 help="Keep every N-th epoch's policy."),
    norm_clip: Optional[float] = typer.Option(None, "--norm-clip",
                                              help="Clip normalised inputs at +-this many std."),
):
    """Branch a run: copy its checkpoint, replay and metrics to DEST with some options changed
    (e.g. a lower learning rate from here on), then continue it with `--resume DEST`."""
    from dgail.loop import fork as fork_run

    run = fork_run(source, dest, command=invoked_command(ctx), epochs=epochs, lr_actor=lr_actor,
                   lr_critic=lr_critic, updates=updates, batch_size=batch_size, noise=noise,
                   random_eps=random_eps, snapshot_every=snapshot_every, norm_clip=norm_clip)
    forked = run.config()["forked_from"]
    changed = ", ".join(f"{k}={v}" for k, v in forked["changes"].items()) or "no changes"
    train = "expert train" if str(forked.get("command") or "").startswith("dgail expert") \
        else "train"
    console.print(f"forked {source} at epoch {forked['epoch']} into {run.path} ({changed}); "
                  f"continue it with: dgail {train} --resume {run.path}")


def print_imitation_table(result: dict) -> None:
    from rich.table import Table

    table = Table(title=f"{result['task']}: imitation of {Path(result['demos']).name} "
                        f"({result['episodes']} tasks)")
    for col in ("", "trajectory MSE (cm²)", "median over tasks", "completion time (steps)",
                "success rate"):
        table.add_column(col, justify="right")
    table.add_row("policy", f"{result['mse_cm2']:.3f}", f"{result['mse_cm2_median']:.3f}",
                  f"{result['completion_time']:.3f}", f"{100 * result['success_rate']:.1f} %")
    table.add_row("demonstrations", "0", "0", f"{result['demo_completion_time']:.3f}",
                  f"{100 * result['demo_success_rate']:.1f} %")
    console.print(table)
    console.print(f"policy: {result['policy']}  (a task never completed counts as 50 steps)")
    r = result.get("mse_readings")
    if r:  # the paper states no MSE convention: the other readings of it
        console.print(f"MSE read otherwise: {r['mse_cm2_per_coordinate']:.3f} cm² per coordinate, "
                      f"{r['mse_m2']:.5f} m², {r['mse_cm2_both_successful']:.3f} cm² on the "
                      f"{r['both_successful_tasks']} tasks both succeed, mean task RMSE "
                      f"{r['rmse_cm']:.3f} cm")

