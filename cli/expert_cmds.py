"""`dgail expert train|eval|export`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from cli.main import console, expert_app, invoked_command, user_errors, write_json_out
from cli.progress import epoch_progress, print_run_summary


@expert_app.command("train")
@user_errors
def expert_train(
    ctx: typer.Context,
    env: str = typer.Option("push", "--env", help="Task: push, pick-and-place, reach, slide."),
    epochs: Optional[int] = typer.Option(
        None, help="Epochs; one epoch = cycles x rollouts x n-envs episodes. Default 100, or with "
                   "--resume the run's own total (give more to extend it)."),
    cycles: int = typer.Option(10, help="Cycles per epoch (collect, then update)."),
    n_envs: int = typer.Option(16, "--n-envs", help="Parallel environments."),
    rollouts: int = typer.Option(1, help="Rollouts of n-envs episodes per cycle."),
    updates: int = typer.Option(40, help="DDPG updates per cycle."),
    batch_size: int = typer.Option(1024, "--batch-size"),
    buffer_episodes: int = typer.Option(20_000, "--buffer-episodes", help="Replay capacity."),
    test_episodes: int = typer.Option(50, "--test-episodes", help="Monitor episodes per epoch."),
    snapshot_every: int = typer.Option(0, "--snapshot-every",
                                       help="Keep every N-th epoch's policy (0: none)."),
    workers: int = typer.Option(2, help="Env worker processes (0: in this process)."),
    norm_clip: float = typer.Option(5.0, "--norm-clip",
                                    help="Clip normalised inputs at +-this many std (HER: 5; "
                                         "10 for pick-and-place, docs/RESULTS.md)."),
    matmul_dtype: str = typer.Option("float32", "--matmul-dtype",
                                     help="float32, or bfloat16 (autocast; fast with AMX)."),
    seed: int = typer.Option(0),
    out: Path = typer.Option(Path("runs"), help="Root for new run directories."),
    run_dir: Optional[Path] = typer.Option(None, "--run-dir", help="Exact run directory to create."),
    resume: Optional[Path] = typer.Option(None, help="Continue the run in this directory."),
):
    """Train a DDPG+HER expert with the env's sparse reward; resumable with --resume RUN_DIR."""
    from dgail.algos.ddpg_her import HERConfig
    from dgail.envs import env_id
    from dgail.expert import train_expert
    from dgail.offpolicy import DDPGConfig
    from dgail.training import LoopConfig

    env_id(env)
    saved = None
    if resume is not None:
        from dgail.runs import RunDir

        saved = RunDir.open(resume).config()
    if epochs is None:
        epochs = saved["loop"]["epochs"] if saved else 100
    config = HERConfig(
        loop=LoopConfig(task=env, epochs=epochs, cycles_per_epoch=cycles, n_envs=n_envs,
                        workers=workers, test_episodes=test_episodes, seed=seed,
                        buffer_episodes=buffer_episodes, snapshot_every=snapshot_every,
                        ddpg=DDPGConfig(matmul_dtype=matmul_dtype, norm_clip=norm_clip)),
        rollouts_per_cycle=rollouts, updates_per_cycle=updates, batch_size=batch_size)
    cycles_per_epoch = saved["loop"]["cycles_per_epoch"] if saved else config.loop.cycles_per_epoch
    with epoch_progress(console, cycles_per_epoch, f"expert {env}") as callbacks:
        run, rows = train_expert(config, out=out, run_dir=run_dir, resume=resume,
                                 callbacks=callbacks, command=invoked_command(ctx))
    print_run_summary(console, run, rows)


@expert_app.command("eval")
@user_errors
def expert_eval(
    env: str = typer.Option("push", "--env"),
    expert: str = typer.Option("builtin", help="'builtin', a checkpoint file or a run directory."),
    episodes: int = typer.Option(1000),
    seed: int = typer.Option(0, help="Selects the held-out task seeds."),
    n_envs: int = typer.Option(16, "--n-envs"),
    workers: int = typer.Option(2),
    json_out: Optional[Path] = typer.Option(None, "--json", help="Write the result here."),
):
    """Success rate and steps to first success on held-out tasks."""
    from dgail.expert import evaluate_expert

    result = evaluate_expert(env, expert, episodes, seed, n_envs=n_envs, workers=workers)
    print_eval_table(result, f"expert {env}")
    write_json_out(result, json_out)


def print_eval_table(result: dict, title: str) -> None:
    table = Table(title=title)
    for col in ("episodes", "success rate", "steps to first success", "completion time"):
        table.add_column(col, justify="right")
    table.add_row(str(result["episodes"]), f"{100 * result['success_rate']:.2f} %",
                  f"{result['mean_steps_to_success']:.2f}", f"{result['completion_time']:.2f}")
    console.print(table)
    console.print(f"policy: {result['policy']}  seeds "
                  f"{result['seed_range'][0]}..{result['seed_range'][1]} (held out)")


@user_errors
def export_policy(
    source: Path = typer.Argument(..., help="A run directory (an expert's or any method's) or a "
                                            "checkpoint file."),
    out: Path = typer.Argument(..., help="Policy file to write (.safetensors)."),
    episodes: int = typer.Option(1000, help="Held-out episodes to measure and record."),
    checkpoint: Optional[str] = typer.Option(
        None, help="Of a run directory: best (by monitor success; the default), last or epoch-N."),
    norm_clip: Optional[float] = typer.Option(
        None, "--norm-clip", help="Clip the normalised inputs at +-this many std instead of the "
                                  "clip trained with (recorded in the file)."),
    force: bool = typer.Option(False, help="Overwrite an existing file."),
):
    """Write a run's policy as a standalone file (loadable by `dgail eval`, and as an expert),
    its held-out success measured and recorded in it (how the builtin policies are made)."""
    import os

    from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path, save_checkpoint
    from dgail.errors import DgailError
    from dgail.evaluation import evaluate_checkpoint

    if out.exists() and not force:
        raise DgailError(f"{out}: exists; pass --force to overwrite")
    if source.is_dir():
        from dgail.runs import RunDir

        RunDir.open(source)
        path = resolve_policy_path(source, checkpoint or "best")
    else:
        path = resolve_policy_path(source, checkpoint)
    policy = PolicyCheckpoint(path)
    drop = ("optimizers", "format_version", "rng", "extra", "replay_total")
    meta = {k: v for k, v in policy.meta.items() if k not in drop}
    meta["kind"] = "policy"
    meta["source_run"] = str(source)
    meta["source_checkpoint"] = str(path)
    if norm_clip is not None:
        if not norm_clip > 0:
            raise DgailError(f"--norm-clip must be positive, not {norm_clip}")
        trained = {name: meta["normalizers"][name]["clip"] for name in ("obs", "goal")}
        for name in ("obs", "goal"):
            meta["normalizers"][name] = {**meta["normalizers"][name], "clip": norm_clip}
        meta["norm_clip_changed"] = {"trained": trained, "exported": norm_clip}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    save_checkpoint(tmp, meta, {"actor": policy.actor})
    try:  # measured as written (with its clip), then moved into place
        result = evaluate_checkpoint(str(tmp), episodes, task=policy.spec.task)
        result["policy"] = str(out)
        print_eval_table(result, f"{policy.meta.get('method', 'policy')} {policy.spec.task}")
        meta["measured"] = {**meta.get("measured", {}), "heldout": result}
        save_checkpoint(tmp, meta, {"actor": policy.actor})
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    console.print(f"wrote {out}")


# `dgail expert export` and `dgail export` are the same command
expert_app.command("export")(export_policy)
