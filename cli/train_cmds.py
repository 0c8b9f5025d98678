"""`dgail train` (learn from demonstrations) and `dgail eval` (evaluate a trained policy)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from cli.main import app, console, invoked_command, user_errors, write_json_out
from cli.progress import epoch_progress, print_run_summary


@app.command("train")
@user_errors
def train(
    ctx: typer.Context,
    demos: Optional[Path] = typer.Option(
        None, help="Demonstrations (.h5 or LeRobot dir). Default: recorded once from the builtin "
                   "expert and cached."),
    env: Optional[str] = typer.Option(None, "--env", help="Task (default: the dataset's, or push)."),
    epochs: int = typer.Option(50, help="Epochs of 100 episodes (n-envs x cycles)."),
    seed: int = typer.Option(0),
    zeta1: float = typer.Option(1.0, help="Weight of -Q in the actor loss."),
    zeta2: float = typer.Option(20.0, help="Weight of the IM loss -log D(s, mu(s))."),
    zeta3: float = typer.Option(1.0, help="Weight of the action loss."),
    updates: int = typer.Option(120, help="N: learning iterations per cycle."),
    disc_updates: int = typer.Option(1, "--disc-updates", help="N_d: D steps per iteration."),
    batch_size: int = typer.Option(256, "--batch-size", help="Samples from each buffer."),
    noise: float = typer.Option(0.1, help="Gaussian exploration noise std."),
    polyak: float = typer.Option(0.95, help="Target update: 1 - delta."),
    reward_action: str = typer.Option("policy", "--reward-action",
                                      help="'policy': r = D(s, mu(s)) (eq. 15); 'stored': D(s, a)."),
    reward_form: str = typer.Option("d", "--reward-form", help="d, -log(1-d) or logit."),
    disc_lr: float = typer.Option(2e-3, "--disc-lr", help="Discriminator learning rate."),
    grad_penalty: float = typer.Option(0.0, "--grad-penalty",
                                       help="R1 gradient penalty on D at demo pairs (0: off)."),
    num_demos: Optional[int] = typer.Option(None, "--num-demos", help="Use the first N episodes."),
    actor_on_demos: bool = typer.Option(True, "--actor-on-demos/--actor-on-exploration",
                                        help="Actor loss on both halves (eq. 16: exploration)."),
    action_loss_mean: str = typer.Option("policy", "--action-loss-mean",
                                         help="'policy' (batch mean of mu) or 'stored'."),
    random_eps: float = typer.Option(0.0, "--random-eps", help="P(uniform random action)."),
    n_envs: int = typer.Option(10, "--n-envs", help="Parallel envs = episodes per cycle."),
    cycles: int = typer.Option(10, help="Cycles per epoch."),
    test_episodes: int = typer.Option(100, "--test-episodes"),
    buffer_episodes: int = typer.Option(10_000, "--buffer-episodes"),
    workers: int = typer.Option(2),
    matmul_dtype: str = typer.Option("auto", "--matmul-dtype",
                                     help="float32, bfloat16, or auto (bfloat16 if the CPU has "
                                          "AMX/AVX512-BF16)."),
    out: Path = typer.Option(Path("runs")),
    run_dir: Optional[Path] = typer.Option(None, "--run-dir"),
    resume: Optional[Path] = typer.Option(None, help="Continue the run in this directory."),
):
    """Learn a task from demonstrations with DGAIL, never using the environment's reward."""
    from dgail.algos.dgail import DGAILConfig
    from dgail.data import load_demos
    from dgail.discriminator import DiscriminatorConfig
    from dgail.offpolicy import DDPGConfig
    from dgail.train import default_demos, train_dgail
    from dgail.training import LoopConfig

    if resume is not None:
        from dgail.runs import RunDir

        saved = RunDir.open(resume).config()
        demos = Path(saved["demos"]) if demos is None else demos
        env = saved["loop"]["task"]
    if demos is None:
        task = env or "push"
        console.print(f"no --demos: using 1000 demonstrations of the builtin {task} expert "
                      f"(recorded once, then cached)")
        from cli.progress import RecordProgress

        progress = RecordProgress(console, 1000)
        try:
            demos = default_demos(task, on_batch=progress)
        finally:
            progress.stop()
    task = env or load_demos(demos).task
    if matmul_dtype == "auto":
        from dgail.offpolicy import best_matmul_dtype

        matmul_dtype = best_matmul_dtype()
    config = DGAILConfig(
        loop=LoopConfig(task=task, epochs=epochs, cycles_per_epoch=cycles, n_envs=n_envs,
                        workers=workers, test_episodes=test_episodes, seed=seed,
                        buffer_episodes=buffer_episodes,
                        ddpg=DDPGConfig(polyak=polyak, adam_betas=(0.9, 0.99),
                                        matmul_dtype=matmul_dtype)),
        disc=DiscriminatorConfig(reward_form=reward_form, lr=disc_lr, grad_penalty=grad_penalty),
        zeta1=zeta1, zeta2=zeta2, zeta3=zeta3, updates_per_cycle=updates,
        disc_updates=disc_updates, batch_size=batch_size, noise_eps=noise,
        reward_action=reward_action, num_demos=num_demos, demos=str(demos),
        actor_on_demos=actor_on_demos, action_loss_mean=action_loss_mean, random_eps=random_eps)
    cycles_per_epoch = saved["loop"]["cycles_per_epoch"] if resume is not None else cycles
    with epoch_progress(console, cycles_per_epoch, f"dgail {task}") as callbacks:
        run, rows = train_dgail(config, demos, out=out, run_dir=run_dir, resume=resume,
                                callbacks=callbacks, command=invoked_command(ctx))
    print_run_summary(console, run, rows)


@app.command("eval")
@user_errors
def evaluate(
    policy_arg: Optional[str] = typer.Argument(
        None, metavar="POLICY", help="A run directory, a checkpoint, or builtin:NAME."),
    policy: Optional[str] = typer.Option(None, "--policy", help="Same as POLICY."),
    episodes: int = typer.Option(100),
    seed: int = typer.Option(0, help="Selects the held-out task seeds."),
    env: Optional[str] = typer.Option(None, "--env", help="Checked against the policy's task."),
    n_envs: int = typer.Option(20, "--n-envs"),
    workers: int = typer.Option(2),
    json_out: Optional[Path] = typer.Option(None, "--json"),
):
    """Success rate of a trained policy on held-out tasks."""
    from cli.expert_cmds import print_eval_table
    from dgail.evaluation import evaluate_checkpoint

    from dgail.errors import DgailError

    policy = policy or policy_arg
    if policy is None:
        raise DgailError("which policy? give a run directory, a checkpoint or builtin:NAME "
                         "(e.g. dgail eval --policy builtin:dgail-push)")
    result = evaluate_checkpoint(policy, episodes, seed, task=env, n_envs=n_envs, workers=workers)
    print_eval_table(result, f"{result['task']} policy")
    write_json_out(result, json_out)
