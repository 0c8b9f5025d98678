"""`dgail expert train|eval` (`dgail expert export` is cli/export_cmds.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from dgail_cli.app import (console, expert_app, invoked_command, print_eval_table,
                           user_errors, video_help, write_json_out, write_videos)

VIDEO = video_help()
from dgail_cli.progress import epoch_progress, print_run_summary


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
    device: Optional[str] = typer.Option(
        None, "--device", help="auto, cpu or cuda[:N] (default cpu; with --resume, continues "
                               "the run there)."),
    threads: Optional[int] = typer.Option(
        None, "--threads", help="torch CPU threads (0: as many as the cores other processes leave "
                             "free, re-measured as it runs)."),
    until_success: Optional[float] = typer.Option(
        None, "--until-success", help="Stop once the monitor's success EWMA is >= this for "
                                      "--patience epochs in a row (default: off)."),
    patience: int = typer.Option(3, help="Epochs in a row for --until-success."),
    out: Path = typer.Option(Path("runs"), help="Root for new run directories."),
    run_dir: Optional[Path] = typer.Option(None, "--run-dir", help="Exact run directory to create."),
    resume: Optional[Path] = typer.Option(None, help="Continue the run in this directory."),
):
    """Train a DDPG+HER expert with the env's sparse reward; resumable with --resume RUN_DIR."""
    from dgail.algos.ddpg_her import HERConfig
    from dgail.envs import env_id
    from dgail.expert import train_expert
    from dgail.offpolicy import DDPGConfig
    from dgail.loop import LoopConfig

    from dataclasses import replace

    from dgail.device import resolve_device

    if resume is not None:  # the run's own config; --epochs (a new total) and --device apply
        from dgail.loop import resumed_config

        config = resumed_config(resume, HERConfig, epochs)
        if device is not None:
            config = replace(config, loop=replace(config.loop, device=resolve_device(device)))
        if threads is not None:
            config = replace(config, loop=replace(config.loop, threads=threads))
    else:
        env_id(env)
        config = HERConfig(
            loop=LoopConfig(task=env, epochs=epochs or 100, cycles_per_epoch=cycles,
                            n_envs=n_envs, workers=workers, test_episodes=test_episodes,
                            seed=seed, buffer_episodes=buffer_episodes,
                            snapshot_every=snapshot_every, device=resolve_device(device),
                            threads=threads or 0, until_success=until_success or None,
                            patience=patience,
                            ddpg=DDPGConfig(matmul_dtype=matmul_dtype, norm_clip=norm_clip)),
            rollouts_per_cycle=rollouts, updates_per_cycle=updates, batch_size=batch_size)
    cycles_per_epoch, env = config.loop.cycles_per_epoch, config.loop.task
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
    video: Optional[Path] = VIDEO["video"],
    video_episodes: int = VIDEO["video_episodes"],
    size: int = VIDEO["size"],
    camera: str = VIDEO["camera"],
):
    """Success rate and steps to first success on held-out tasks (with --video, MP4s of the
    first ones)."""
    from dgail.expert import evaluate_expert

    if video is not None:
        spec = f"builtin:expert-{env}" if expert == "builtin" else expert
        write_videos(spec, video, video_episodes, seed, env, size, camera)

    result = evaluate_expert(env, expert, episodes, seed, n_envs=n_envs, workers=workers)
    print_eval_table(result, f"expert {env}")
    write_json_out(result, json_out)
