"""`dgail train` (learn from demonstrations) and `dgail eval` (evaluate a trained policy)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from dgail_cli.app import (app, console, invoked_command, print_eval_table, user_errors, video_help,
                     write_json_out, write_videos)

VIDEO = video_help()
from dgail_cli.progress import RecordProgress, epoch_progress, print_run_summary


def _opt(help_text: str, *flags: str):
    """An option that is None unless given, so each method keeps its own default."""
    return typer.Option(None, *flags, help=help_text)


@app.command("train")
@user_errors
def train(
    ctx: typer.Context,
    method: str = typer.Option("dgail", help="dgail, ddpg-her, ddpgfd, ddpg-gail, sgail or bc "
                                             "(docs/methods.md)."),
    demos: Optional[Path] = typer.Option(
        None, help="Demonstrations (.h5 or LeRobot dir). Default: recorded once from the builtin "
                   "expert and cached."),
    env: Optional[str] = typer.Option(None, "--env", help="Task (default: the dataset's, or push)."),
    epochs: Optional[int] = typer.Option(
        None, help="Epochs of 100 episodes (n-envs x cycles); default 50 (20 where dgail adds "
                   "the success bonus by default), or with --resume the run's own total (give "
                   "more to extend it)."),
    seed: int = typer.Option(0, help="Seeds everything (networks, tasks, sampling): the same "
                                     "seed gives the same numbers on CPU."),
    preset: Optional[str] = typer.Option(
        None, help="'paper': the paper's settings (section 4.2, eqs. 12-16) and the HER "
                   "baselines' schedule where it is silent (docs/methods.md); 'paper-plus': "
                   "the same with dgail's four measured departures that reach the paper's "
                   "figures (relative inputs, 10 000 demos, log-odds reward, noise 0.1); "
                   "options given beside it override it."),
    zeta1: Optional[float] = _opt("Weight of -Q in the actor loss (dgail: 1)."),
    zeta2: Optional[float] = _opt("Weight of the IM loss -log D(s, mu(s)) (dgail: 20)."),
    zeta3: Optional[float] = _opt("Weight of the action loss (dgail: 1)."),
    updates: Optional[int] = _opt("N: learning iterations per cycle (off-policy: 120)."),
    disc_updates: Optional[int] = _opt("N_d: D steps per iteration (sgail: per rollout).",
                                       "--disc-updates"),
    batch_size: Optional[int] = _opt("Samples from each buffer (256).", "--batch-size"),
    noise: Optional[float] = _opt("Gaussian exploration noise std (dgail 0.1, HER 0.2)."),
    random_eps: Optional[float] = _opt("P(uniform random action) (dgail 0, HER 0.3).",
                                       "--random-eps"),
    polyak: Optional[float] = _opt("Target update: 1 - delta (0.95)."),
    norm_clip: Optional[float] = _opt("Clip normalised inputs at +-this many std (10; the HER "
                                      "baselines use 5, docs/RESULTS.md section 2.2.7).",
                                      "--norm-clip"),
    input_frame: Optional[str] = _opt(
        "Network inputs: 'absolute' (as the env gives them) or 'relative' (goal as an offset from "
        "the object, no absolute positions; translation-invariant).", "--input-frame"),
    reward_action: Optional[str] = _opt("'policy': r = D(s, mu(s)) (eq. 15); 'stored': D(s, a).",
                                        "--reward-action"),
    disc_gen_action: Optional[str] = _opt(
        "D's generator pairs (eq. 12): 'stored' (the replayed, noisy action; default) or "
        "'policy' (s, mu(s)), detached, or 'demo-states' (s_demo, mu(s_demo)): the policy's "
        "action at the demonstration's own states.", "--disc-gen-action"),
    minibatch_per: Optional[str] = _opt(
        "'iteration': a fresh minibatch and reward in each of the N iterations (default); "
        "'cycle': Algorithm 1's steps 11-13 read literally, one minibatch and its eq. (15) reward "
        "per cycle, reused by the N iterations (eager updates only).", "--minibatch-per"),
    log_eps: Optional[float] = _opt(
        "-log D with D clipped to [eps, 1-eps] (no gradient where D < eps; float32 code of the "
        "paper's era); 0 = exact softplus (default).", "--log-eps"),
    reward_form: Optional[str] = _opt("d (dgail), -log(1-d) (sgail), logit (dgail below 1000 "
                                      "demos) or logit-std (standardised per batch).",
                                      "--reward-form"),
    disc_lr: Optional[float] = _opt("Discriminator learning rate (2e-3).", "--disc-lr"),
    grad_penalty: Optional[float] = _opt("R1 gradient penalty on D at demo pairs (0: off).",
                                         "--grad-penalty"),
    pu_prior: Optional[float] = _opt("Positive-unlabelled D: the share of generator pairs taken "
                                     "as expert-like (0: eq. 12).", "--pu-prior"),
    reward_clip: Optional[float] = _opt("Clip the reward from D to [-c, c] (0: off).",
                                        "--reward-clip"),
    disc_sees: Optional[str] = _opt(
        "What D judges: 'state-action' (default, D(s|g, a) as eq. 12) or 'state' (D(s|g): "
        "the action input held at zero, a state-only reward).", "--disc-sees"),
    disc_input_noise: Optional[float] = _opt(
        "Std of Gaussian noise on D's training inputs (normalised s|g and action; 0: off).",
        "--disc-input-noise"),
    num_demos: Optional[int] = _opt("Use the first N demonstration episodes (without --demos: of the "
                                    "builtin expert's, dgail 1000, the others 10000).",
                                    "--num-demos"),
    demo_relabel: Optional[float] = _opt(
        "P(a demo pair's goal is replaced by one achieved later in the same demo): expert "
        "relabelling (bc, dgail: 0; ddpgfd: HER's 0.8).", "--demo-relabel"),
    demo_rotate: Optional[str] = _opt(
        "bc, dgail, ddpgfd: turn each sampled demo pair about the vertical axis through its "
        "block: 'c4' (quarter turns), 'so2' (any angle) or 'none' (default; bc and dgail below "
        "1000 demos: c4).", "--demo-rotate"),
    demo_failures: Optional[str] = _opt(
        "dgail, bc, ddpgfd: 'relabel' gives each demonstration that misses its goal the goal it "
        "did reach (its final achieved goal), 'keep' (default) leaves it as recorded.",
        "--demo-failures"),
    demo_idle: Optional[str] = _opt(
        "dgail, bc, ddpgfd: 'skip' learns from no idle step (no motion, gripper unchanged) taken "
        "before a demonstration reaches its goal, 'keep' from every step. Default: dgail skips "
        "them when they are 5 % of the steps or more (it says so).", "--demo-idle"),
    demo_speed: Optional[str] = _opt(
        "dgail, bc, ddpgfd: 'contract' makes each two demonstration steps one (the same states, "
        "the two motions added), 'scale' multiplies every motion by one factor per file so that "
        "its typical command (the median before the goal) becomes the arm's largest, 'keep' "
        "(default) as recorded.", "--demo-speed"),
    gen_relabel: Optional[float] = _opt("dgail: the same 'future' relabelling of the generator's "
                                        "transitions for D and the critic (0).", "--gen-relabel"),
    success_reward: Optional[float] = _opt(
        "dgail: weight of a success bonus, a classifier of the demos' next states by their "
        "recorded per-step success, added to D's reward. Default: 20 on push where 5 % of the "
        "demonstrations or more miss their goal (it says so), else 0 (off).", "--success-reward"),
    demo_ratio: Optional[float] = _opt("Demo samples per exploration sample (1).", "--demo-ratio"),
    bc_weight: Optional[float] = _opt("Weight of a BC loss on demo rows (dgail 1000, ddpgfd 0).",
                                      "--bc-weight"),
    q_filter: Optional[bool] = typer.Option(None, "--q-filter/--no-q-filter",
                                            help="BC only where Q prefers the demo action."),
    pretrain_steps: Optional[int] = _opt("dgail: behaviour-cloning steps on the demos before "
                                         "epoch 0 (no env interaction).", "--pretrain-steps"),
    her_k: Optional[int] = _opt("HER relabelled goals per real goal (4).", "--her-k"),
    n_steps: Optional[int] = _opt("sgail: PPO rollout steps per env (500).", "--n-steps"),
    actor_on_demos: Optional[bool] = typer.Option(
        None, "--actor-on-demos/--actor-on-exploration",
        help="dgail: actor loss on both halves (default) or exploration only (eq. 16)."),
    target_updates: Optional[str] = _opt("dgail: soft target updates once per 'episode' "
                                         "(default) or per 'cycle'.", "--target-updates"),
    im_rows: Optional[str] = _opt("dgail: IM loss over 'demos' rows (default), 'all' actor "
                                  "rows or 'exploration'.", "--im-rows"),
    action_loss_mean: Optional[str] = _opt("'policy' (batch mean of mu) or 'stored'.",
                                           "--action-loss-mean"),
    n_envs: Optional[int] = _opt("Parallel envs = episodes per cycle (10).", "--n-envs"),
    cycles: Optional[int] = _opt("Cycles per epoch (10; sgail 1)."),
    test_episodes: Optional[int] = _opt("Evaluation episodes per epoch (100).", "--test-episodes"),
    snapshot_every: Optional[int] = _opt("Keep every N-th epoch's policy as "
                                         "checkpoints/epoch-<row> (0: none).", "--snapshot-every"),
    device: Optional[str] = _opt(
        "auto, cpu or cuda[:N]: where the networks and updates run (default cpu; auto: a GPU "
        "when torch sees one). With --resume, continues the run there.", "--device"),
    threads: Optional[int] = _opt(
        "torch CPU threads for the updates (0, default: as many as the cores other processes "
        "leave free, re-measured as it runs; the numbers do not depend on it).", "--threads"),
    until_success: Optional[float] = _opt(
        "Stop once the monitor's success EWMA is >= this for --patience epochs in a row (0: "
        "off). Default for `dgail train` without --epochs or --preset: 0.95.", "--until-success"),
    patience: Optional[int] = _opt("Epochs in a row for --until-success (3)."),
    val_demos: Optional[Path] = _opt("Held-out demonstrations (e.g. from `dgail demos split`): "
                                     "each epoch the policy's action error and D's output on "
                                     "them and on training demos (val/* in metrics.csv).",
                                     "--val-demos"),
    buffer_episodes: Optional[int] = _opt("Replay capacity in episodes (10000).",
                                          "--buffer-episodes"),
    workers: Optional[int] = _opt("Processes stepping the envs (2)."),
    matmul_dtype: Optional[str] = _opt("float32, bfloat16, or auto (default: bfloat16 if the CPU "
                                       "has AMX/AVX512-BF16).", "--matmul-dtype"),
    compile_updates: Optional[bool] = typer.Option(
        None, "--compile/--no-compile",
        help="Each learning iteration as one torch.compile graph (the off-policy methods; "
             "~1 min of compilation at start)."),
    out: Path = typer.Option(Path("runs"), help="Where new run directories go "
                                                "(OUT/<method>/<task>/<stamp>-s<seed>)."),
    run_dir: Optional[Path] = typer.Option(None, "--run-dir", help="The run directory itself "
                                                                    "(default: under --out)."),
    resume: Optional[Path] = typer.Option(None, help="Continue the run in this directory."),
):
    """Learn a task: DGAIL from demonstrations (never the env's reward) or a baseline."""
    from dgail.methods import train as train_method
    from dgail.resolve import resolve_training

    plan = resolve_training(
        method, demos, env, preset, resume, say=console.print,
        on_record=lambda n: RecordProgress(console, n),
        **{k: v for k, v in ctx.params.items() if k not in ("method", "demos", "env", "preset",
                                                            "resume")})
    method, config, demos = plan.method, plan.config, plan.demos
    cycles_per_epoch, task = config.loop.cycles_per_epoch, config.loop.task
    with epoch_progress(console, cycles_per_epoch, f"{method} {task}") as callbacks:
        run, rows = train_method(method, config, demos, out=out, run_dir=run_dir, resume=resume,
                                 callbacks=callbacks, command=invoked_command(ctx),
                                 demo_data=plan.demo_data)
    print_run_summary(console, run, rows)


TRAIN_PANELS = {
    "Start here": ("method", "demos", "env", "num_demos", "epochs", "seed", "preset",
                   "until_success", "resume", "run_dir", "out", "device"),
    "Demonstrations": ("demo_failures", "demo_idle", "demo_speed", "demo_rotate", "demo_relabel",
                       "demo_ratio", "val_demos"),
    "Method": ("zeta1", "zeta2", "zeta3", "bc_weight", "q_filter", "pretrain_steps",
               "success_reward", "noise",
               "random_eps", "reward_form", "input_frame", "disc_lr", "disc_updates", "updates",
               "batch_size", "polyak", "norm_clip", "target_updates", "im_rows",
               "actor_on_demos", "her_k", "n_steps"),
    "Training loop": ("n_envs", "cycles", "test_episodes", "snapshot_every", "buffer_episodes",
                      "patience"),
    "Performance (the numbers do not depend on these)": ("threads", "workers", "compile_updates",
                                                        "matmul_dtype"),
    "Paper readings (measured, used by no default or preset; docs/methods.md)": (
        "reward_action", "disc_gen_action", "minibatch_per", "log_eps", "grad_penalty",
        "pu_prior", "reward_clip", "disc_input_noise", "disc_sees", "gen_relabel",
        "action_loss_mean"),
}
"""`dgail train --help` in panels: the dozen options most runs need first, the readings of the
paper that were measured and not kept last."""


def _panels(command, panels: dict[str, tuple[str, ...]]) -> None:
    import inspect

    params = {name: p.default for name, p in inspect.signature(command).parameters.items()
              if name != "ctx"}
    placed = [name for names in panels.values() for name in names]
    missing, extra = set(params) - set(placed), set(placed) - set(params)
    if missing or extra or len(placed) != len(set(placed)):
        raise RuntimeError(f"panels of {command.__name__}: missing {sorted(missing)}, "
                           f"unknown {sorted(extra)}")
    for panel, names in panels.items():
        for name in names:
            params[name].rich_help_panel = panel


_panels(train, TRAIN_PANELS)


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

