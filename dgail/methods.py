"""Library entry points for `dgail train --method M`: one registry of methods, one way to build
their configs from options, one launcher. Every method writes the same run directory."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from dgail.errors import DgailError
from dgail.loop import Callbacks, LoopConfig, launch


def demo_cache_dir() -> Path:
    root = os.environ.get("DGAIL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "dgail")
    return Path(root) / "demos"


DEFAULT_UNTIL_SUCCESS = 0.95
"""`dgail train` (dgail) without --epochs or --preset stops once the monitor's success EWMA has
been >= this for LoopConfig.patience (3) epochs in a row."""



def early_stop(method: str, preset: str | None, epochs: int | None,
               until_success: float | None) -> float | None:
    """LoopConfig.until_success of a new run: as given (0: off), else DEFAULT_UNTIL_SUCCESS for
    dgail when neither --epochs nor --preset asks for a fixed length, else off."""
    if until_success is not None:
        return until_success or None
    if method == "dgail" and preset is None and epochs is None:
        return DEFAULT_UNTIL_SUCCESS
    return None


DEFAULT_NUM_DEMOS = 10_000
"""Episodes `dgail train` records from the builtin expert when no --demos is given, for the
methods without an entry in METHOD_NUM_DEMOS."""
METHOD_NUM_DEMOS = {"dgail": 1000}
"""Per method, the builtin expert's episodes it learns from when no --demos is given. dgail: 1000
push demonstrations at its defaults for that many (FEW_DEMOS) gave 96.0-97.8 % held-out after 3-6
epochs (2 seeds; the defaults on 10 000: 97.4-99.0 %), 1000 pick-and-place 99.0 % after 3
(docs/RESULTS.md section 2.0), and recording 1000 takes about a minute instead of nine."""


def default_num_demos(method: str) -> int:
    """The builtin expert's episodes `method` learns from when no --demos is given."""
    return METHOD_NUM_DEMOS.get(method, DEFAULT_NUM_DEMOS)


def default_demos_path(task: str, n: int = DEFAULT_NUM_DEMOS, seed: int = 0) -> Path:
    """Where `default_demos` caches them (the name holds the expert's checksum, so a newer
    shipped expert records afresh)."""
    from dgail.recording.experts import sha256
    from dgail.checkpoints import builtin_expert_path

    expert = sha256(builtin_expert_path(task))[:12]
    return demo_cache_dir() / f"{task}-builtin-{expert}-n{n}-s{seed}.h5"


def default_demos(task: str, n: int = DEFAULT_NUM_DEMOS, seed: int = 0, on_batch=None) -> Path:
    """Demonstrations from the builtin expert, recorded on first use and cached. The expert is
    deterministic and episode i's task depends on i alone, so the first k episodes of any n >= k
    are the same k demonstrations."""
    from dgail.data.parts import parts_dir
    from dgail.recording.experts import RecordConfig, record_demos

    path = default_demos_path(task, n, seed)
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        kwargs = {"on_batch": on_batch} if on_batch else {}
        record_demos(RecordConfig(task=task, n=n, seed=seed), path,
                     resume=parts_dir(path).exists(), **kwargs)
    return path


# Options a user may set, and where each lives in a method's config (dotted field path).
LOOP_OPTIONS = {
    "epochs": "loop.epochs", "seed": "loop.seed", "n_envs": "loop.n_envs",
    "cycles": "loop.cycles_per_epoch", "test_episodes": "loop.test_episodes",
    "buffer_episodes": "loop.buffer_episodes", "workers": "loop.workers",
    "snapshot_every": "loop.snapshot_every", "val_demos": "loop.val_demos",
    "until_success": "loop.until_success", "patience": "loop.patience", "device": "loop.device",
    "threads": "loop.threads",
}
DDPG_OPTIONS = {"polyak": "loop.ddpg.polyak", "matmul_dtype": "loop.ddpg.matmul_dtype",
                "compile_updates": "loop.ddpg.compile_updates",
                "norm_clip": "loop.ddpg.norm_clip", "input_frame": "loop.ddpg.input_frame"}
DISC_OPTIONS = {"reward_form": "disc.reward_form", "disc_lr": "disc.lr",
                "grad_penalty": "disc.grad_penalty", "pu_prior": "disc.pu_prior",
                "reward_clip": "disc.reward_clip", "disc_input_noise": "disc.input_noise",
                "disc_sees": "disc.sees",
                "log_eps": "disc.log_eps",
                "disc_updates": "disc_updates",
                "num_demos": "num_demos"}
DGAIL_OPTIONS = {
    **LOOP_OPTIONS, **DDPG_OPTIONS, **DISC_OPTIONS,
    "zeta1": "zeta1", "zeta2": "zeta2", "zeta3": "zeta3", "updates": "updates_per_cycle",
    "batch_size": "batch_size", "noise": "noise_eps", "random_eps": "random_eps",
    "reward_action": "reward_action", "disc_gen_action": "disc_gen_action",
    "minibatch_per": "minibatch_per",
    "actor_on_demos": "actor_on_demos",
    "action_loss_mean": "action_loss_mean", "demo_ratio": "demo_ratio",
    "bc_weight": "bc_weight", "q_filter": "bc_q_filter", "im_rows": "im_rows",
    "target_updates": "target_updates", "pretrain_steps": "pretrain_steps",
    "demo_relabel": "demo_relabel", "gen_relabel": "gen_relabel", "demo_rotate": "demo_rotate",
    "demo_failures": "demo_failures", "demo_idle": "demo_idle", "demo_speed": "demo_speed",
    "success_reward": "success_reward",
}
DDPG_GAIL_OPTIONS = {k: v for k, v in DGAIL_OPTIONS.items()
                     if k not in ("zeta2", "zeta3", "actor_on_demos", "action_loss_mean",
                                  "bc_weight", "q_filter", "im_rows", "pretrain_steps")}
HER_OPTIONS = {
    **LOOP_OPTIONS, **DDPG_OPTIONS, "updates": "updates_per_cycle", "batch_size": "batch_size",
    "noise": "noise_eps", "random_eps": "random_eps", "her_k": "her_k",
}
DDPGFD_OPTIONS = {**HER_OPTIONS, "demo_ratio": "demo_ratio", "bc_weight": "bc_weight",
                  "q_filter": "q_filter", "num_demos": "num_demos", "demo_relabel": "demo_relabel",
                  "demo_rotate": "demo_rotate", "demo_failures": "demo_failures",
                  "demo_idle": "demo_idle", "demo_speed": "demo_speed"}
BC_OPTIONS = {**LOOP_OPTIONS, "norm_clip": "loop.ddpg.norm_clip",
              "input_frame": "loop.ddpg.input_frame", "updates": "updates_per_cycle",
              "batch_size": "batch_size", "num_demos": "num_demos", "demo_relabel": "demo_relabel",
              "demo_rotate": "demo_rotate", "demo_failures": "demo_failures",
              "demo_idle": "demo_idle", "demo_speed": "demo_speed"}
SGAIL_OPTIONS = {**LOOP_OPTIONS, **DISC_OPTIONS, "n_steps": "n_steps",
                 "norm_clip": "loop.ddpg.norm_clip", "input_frame": "loop.ddpg.input_frame"}

# The loop every off-policy method in `dgail train` shares: an epoch is 10 cycles of 10 parallel
# episodes (100 episodes, as in the paper), Adam betas (0.9, 0.99) as the paper's section 4.2.
TRAIN_LOOP = LoopConfig(n_envs=10, cycles_per_epoch=10, buffer_episodes=10_000)
TRAIN_NORM_CLIP = 10.0
"""Inputs clipped at +-10 std, not the HER baselines' 5: at 5 the policy cannot see the block
above ~0.35 m over the table (pick-and-place goals reach 0.45 m; docs/RESULTS.md sections 1.2, 2.2.7)."""


@dataclass(frozen=True)
class Method:
    name: str
    summary: str
    needs_demos: bool
    options: dict[str, str]
    default_config: Callable[[], Any]
    make_trainer: Callable[[Any, Any, Any], Any]
    finalize: Callable[[Any], Any] = lambda config: config
    """Applied after the options (e.g. DGAIL's target clip, DDPG-GAIL's fixed zetas)."""


def _offpolicy_loop(**kw) -> LoopConfig:
    return dataclasses.replace(TRAIN_LOOP, ddpg=dataclasses.replace(
        TRAIN_LOOP.ddpg, adam_betas=(0.9, 0.99), norm_clip=TRAIN_NORM_CLIP), **kw)


def _sgail_default():
    from dgail.algos.sgail import SGAILConfig
    loop = SGAILConfig().loop
    return SGAILConfig(loop=dataclasses.replace(
        loop, ddpg=dataclasses.replace(loop.ddpg, norm_clip=TRAIN_NORM_CLIP)))


# `dgail train` defaults for dgail, chosen by measurement (docs/RESULTS.md section 2.2); the
# dataclass defaults stay fixed, so that existing runs' config.json files resume faithfully.
DGAIL_TRAIN_DEFAULTS = {"bc_weight": 1000.0, "im_rows": "demos", "target_updates": "episode",
                        "pretrain_steps": 10_000}


FEW_DEMOS = {"dgail": 1000, ("dgail", "push"): 10_000, "bc": 1000}
"""A method trained on fewer demonstration episodes than this takes its FEW_DEMO_DEFAULTS too; a
(method, task) entry wins over the method's. dgail on push: below 10 000, since with 1000 push
demonstrations the defaults of 10 000 plateau at ~0.91 per epoch (90.6 % held-out) and these
reach 96.0-97.8 % (docs/RESULTS.md section 2); on pick-and-place 1000 demonstrations keep the
defaults of 10 000 (99.0 %; these gave 97.0 %)."""


def few_demos_below(method: str, task: str) -> int:
    """The number of demonstrations below which `method` on `task` takes its FEW_DEMO_DEFAULTS."""
    return FEW_DEMOS.get((method, task), FEW_DEMOS.get(method, 0))


FEW_DEMO_DEFAULTS = {
    "dgail": {"reward_form": "logit", "input_frame": "relative", "disc_lr": 2e-4,
              "demo_rotate": "c4"},
    "bc": {"demo_rotate": "c4"},
}
"""Per method, its defaults below FEW_DEMOS demonstrations (options a user gives still win).

dgail: the reward log D - log(1 - D) instead of D, translation-invariant inputs, and D learning 10
times slower than the paper's 2e-3. Chosen on validation tasks with 25 and 100 push
demonstrations: D separates the few demonstrations from the generator's pairs almost perfectly
and the reward D is ~0 on everything the policy does, while the log-odds still rank its pairs; at
D's own rate D sharpens on the same 25 episodes until its ranking no longer guides the policy
(push 25 peaks near epoch 20 and declines), at 2e-4 it keeps improving to 40 epochs. Quarter-turned
demonstrations (as for bc) lifted push 25 on the validation tasks from 72.5 % to 87.5 %.

bc: demonstrations turned by random quarter turns about the block's vertical axis
(dgail.symmetry). On validation tasks it doubled what bc learns from 10 and 25 demonstrations of
either task and raised 100 push demonstrations from 55 % to 72 % (docs/RESULTS.md section 6)."""


def few_demo_defaults(method: str, task: str, n_demos: int | None, preset: str | None = None
                      ) -> dict[str, Any]:
    """Option -> value that `dgail train` adds for `method` trained on `n_demos` episodes of
    `task`."""
    if preset is not None or n_demos is None or n_demos >= few_demos_below(method, task):
        return {}
    return dict(FEW_DEMO_DEFAULTS.get(method, {}))


DEMO_QUALITY_DEFAULTS = {"dgail": {"demo_idle": "skip", "success_reward": 20.0}}
"""Per method, what `dgail train` does with imperfect demonstrations (dgail.data.imperfect),
each only where the file needs it (demo_quality_defaults); options a user gives still win.
dgail skips idle steps: on the keyboard-style demonstrator's 100 push episodes (20 epochs) the
monitor's mean over epochs 11-19 rose from 0.526 / 0.548 to 0.718 / 0.730 (seeds 0 / 1) and the
held-out success from 52.6 / 53.6 % (40 epochs) to 66.8 / 73.6 % (docs/results/exp5-demo-quality,
7.1). Where FAILED_SHARE or more of the episodes miss their goal, dgail adds the success bonus
(dgail.success, weight 20): on the same demonstrations (78 % successful, idle steps skipped) the
held-out success at 20 epochs rose from 66.8 / 73.6 % to 90.8 / 90.4 % and on the weaker
expert's (50 % successful) from 28.6 % (40 epochs) to 66.0 % (63.8 / 68.2 %; 7.5); files of
successful episodes (the expert's recordings) are trained as before; push only
(SUCCESS_REWARD_TASKS). Relabelling failures (`demo_failures`) is not a default: on the same
demonstrations it left the monitor where it was (0.522 alone against 0.526; 0.696 with the skip
against 0.718)."""
IDLE_SHARE = 0.05
"""Skip idle steps when at least this share of the steps are idle before the goal is reached
(the keyboard-style demonstrator: 16 %; the builtin expert: 0.04 %)."""
SLOW_COMMAND = 0.75
"""Move demonstrations at the arm's full speed when their typical motion command
(dgail.data.imperfect.motion_command) is at most this share of the largest (the keyboard-style
demonstrator: 0.5; the builtin expert: 0.98; the expert with action noise 0.3: 0.96), where
DEMO_QUALITY_DEFAULTS names a demo_speed. None does: on the keyboard-style demonstrations both
transforms (scale, contract) made the cloned policy worse (docs/methods.md)."""
SUCCESS_REWARD_TASKS = ("push",)
"""The tasks on which the success bonus is a default (where it was measured to help: push, from
the keyboard-style demonstrator's and the weaker expert's files). On pick-and-place, from the
keyboard-style demonstrator's 100 episodes (80 % successful), it held 78.8 % after 20 epochs
against the defaults' 79.8 % after 40 (seed 0; section 7.5): no gain measured, so there it is an
option."""
SUCCESS_BONUS_EPOCHS = 20
"""`dgail train`'s length where it adds the success bonus by default and no --epochs is given
(instead of the 50 of LoopConfig; the early stop at DEFAULT_UNTIL_SUCCESS stays): those runs are on
their plateau by then: from the keyboard-style demonstrator's 100 push episodes the last checkpoint
held 90.8 % after 20 epochs and 89.0 % after 40 (seed 0; seed 1 90.4 % after 20), from the weaker
expert's 63.8 / 68.2 % after 20 and 62.8 / 68.0 % after 40 (seeds 0 / 1), where 50 epochs
take 45-60 minutes on a 2-core CPU (docs/results/exp5-demo-quality, section 7.5)."""
FAILED_SHARE = 0.05
"""Add the success bonus (or relabel failed demonstrations, where DEMO_QUALITY_DEFAULTS names a
demo_failures) when at least this share of the episodes failed (the
keyboard-style demonstrator: 22 %; the builtin expert's recordings: 0.2 % of 1000, 0.4 % of
10 000, left as recorded: their runs were measured so)."""


def demo_quality_defaults(method: str, demos, preset: str | None = None
                          ) -> list[tuple[str, Any, str]]:
    """(option, value, why) that `dgail train` adds for `method` learning from `demos` (the
    episodes it will learn from), judged from the demonstrations themselves: their goals and
    achieved goals (the success metadata is not needed) and their actions."""
    import numpy as np

    from dgail.data.imperfect import failed_episodes, motion_command, moving_steps
    from dgail.envs import success_threshold

    wanted = DEMO_QUALITY_DEFAULTS.get(method, {})
    if preset is not None or not wanted:
        return []
    threshold = success_threshold(demos.task)
    out = []
    failed = int(failed_episodes(demos, threshold).sum())
    n = demos.n_episodes
    if "demo_failures" in wanted and failed >= FAILED_SHARE * n:
        every = "all" if failed == n else f"{failed} of"
        out.append(("demo_failures", wanted["demo_failures"],
                    f"{every} {n} demonstrations miss their goal at the last step: each is "
                    f"given the goal it reached (--demo-failures keep: as recorded)"))
    idle = 1.0 - float(moving_steps(demos, threshold).mean())
    if "demo_idle" in wanted and idle >= IDLE_SHARE:
        out.append(("demo_idle", wanted["demo_idle"],
                    f"{100 * idle:.0f} % of the demonstrations' steps are idle before their "
                    f"goal is reached: those are skipped (--demo-idle keep: all steps)"))
    recorded = float(np.mean(demos.is_success)) if demos.n_episodes else 0.0
    if "success_reward" in wanted and demos.task in SUCCESS_REWARD_TASKS \
            and failed >= FAILED_SHARE * n and 0.0 < recorded < 1.0:
        out.append(("success_reward", wanted["success_reward"],
                    f"{failed} of {n} demonstrations miss their goal at the last step: the "
                    f"reward adds {wanted['success_reward']:g} x a success classifier learnt from "
                    f"their recorded per-step success, so that the policy is paid for reaching "
                    f"the goal rather than for moving as they do (--success-reward 0: off)"))
    if "demo_speed" in wanted:
        command = motion_command(demos, threshold)
        if 0.0 < command <= SLOW_COMMAND:
            out.append(("demo_speed", wanted["demo_speed"],
                        f"the demonstrations command {100 * command:.0f} % of the arm's largest "
                        f"motion step: their motion is scaled by {1 / command:.2f} "
                        f"(--demo-speed keep: as recorded)"))
    return out


def failed_demos_note(demos, failures: str) -> str | None:
    """A line for a training that learns from `demos` as recorded (`failures` 'keep') although
    at least FAILED_SHARE of them miss their goal at the last step (judged from the goals, so a
    file without success metadata is judged the same way): what is done, and what else can be."""
    from dgail.data.imperfect import failed_episodes
    from dgail.envs import success_threshold

    if failures != "keep":
        return None
    n = demos.n_episodes
    failed = int(failed_episodes(demos, success_threshold(demos.task)).sum())
    if failed < FAILED_SHARE * n:
        return None
    every = "all" if failed == n else f"{failed} of"
    return (f"{every} {n} demonstrations miss their goal at the last step and are learnt from "
            f"as recorded (--demo-failures relabel gives each the goal it reached; `dgail demos "
            f"filter --success-only` keeps the successes; docs/methods.md)")


def _dgail_default():
    from dgail.algos.dgail import DGAILConfig
    return DGAILConfig(loop=_offpolicy_loop(), **DGAIL_TRAIN_DEFAULTS)


def _ddpg_gail_default():
    from dgail.algos.dgail import DGAILConfig
    return DGAILConfig(loop=_offpolicy_loop(), target_updates="episode")


BC_INPUT_FRAME = "relative"
"""`dgail train --method bc` sees translation-invariant inputs by default: chosen on validation
tasks, it cloned push better at every number of demonstrations measured (10 to 1000) and
pick-and-place at 25 (docs/RESULTS.md section 6)."""


def _bc_default():
    from dgail.algos.bc import BCConfig
    loop = _offpolicy_loop()
    return BCConfig(loop=dataclasses.replace(
        loop, ddpg=dataclasses.replace(loop.ddpg, input_frame=BC_INPUT_FRAME)))


def _her_default(cls):
    # equal work to DGAIL: the same updates per cycle and batch per buffer
    return lambda: cls(loop=_offpolicy_loop(), rollouts_per_cycle=1, updates_per_cycle=120,
                       batch_size=256)


PAPER_WORKERS = 1.5
"""k of `--preset paper`: the paper's "epoch of 100 episodes" read as the OpenAI-baselines HER
logger's per-worker count with k workers, i.e. k x 100 episodes per epoch and every update on
k x 256 samples per buffer (k workers' gradients averaged). k is fixed by reproducing the
paper's DDPG+HER curve (docs/methods.md, "--preset paper"); every method uses the same k."""

PAPER_DEMOS = 1000
"""Demonstrations under `--preset paper` (the paper does not say how many it used)."""


def paper_settings(method: str, k: float = PAPER_WORKERS) -> dict[str, Any]:
    """Config field -> value of `--preset paper` for `method`: the paper's section 4.2,
    Algorithm 1 and eqs. (12)-(16) where they state a value, the OpenAI-baselines HER schedule
    (baselines/her/experiment/config.py) where they do not; docs/methods.md lists each with
    its source. k may be a multiple of 0.5 (2k episodes per cycle)."""
    if k <= 0 or (2 * k) % 1:
        raise DgailError(f"the paper preset's k must be a positive multiple of 0.5, not {k}")
    loop = {  # baselines: n_cycles 50, buffer 1e6 transitions, norm_clip 5; paper: Adam, gamma
        "loop.cycles_per_epoch": 50, "loop.buffer_episodes": 20_000,
        "loop.ddpg.gamma": 0.98, "loop.ddpg.lr_actor": 1e-3, "loop.ddpg.lr_critic": 1e-3,
        "loop.ddpg.adam_betas": (0.9, 0.99), "loop.ddpg.polyak": 0.95,
        "loop.ddpg.norm_clip": 5.0, "loop.ddpg.clip_obs": 200.0,
        "loop.ddpg.input_frame": "absolute",
    }
    # baselines: rollout_batch_size 2 episodes per worker per cycle, n_batches 40 of 256
    offpolicy = {**loop, "loop.n_envs": int(2 * k), "updates_per_cycle": 40,
                 "batch_size": int(256 * k)}
    her = {**offpolicy, "rollouts_per_cycle": 1, "her_k": 4, "noise_eps": 0.2,
           "random_eps": 0.3, "action_l2": 1.0}
    gail = {  # eq. (16) on the exploration pairs, no BC term, no pretraining; D lr 2e-3
        **offpolicy, "zeta1": 1.0, "zeta2": 20.0, "zeta3": 1.0, "actor_on_demos": False,
        "im_rows": "all", "action_loss_mean": "policy", "bc_weight": 0.0,
        "pretrain_steps": 0, "target_updates": "cycle", "demo_ratio": 1.0,
        "reward_action": "policy", "disc.reward_form": "d", "disc.lr": 2e-3,
        "disc.adam_betas": (0.9, 0.99), "disc.log_eps": 0.0, "disc_gen_action": "stored",
        "minibatch_per": "iteration",
        "disc_updates": 1, "noise_eps": 0.2, "random_eps": 0.0, "demo_relabel": 0.0,
        "gen_relabel": 0.0, "num_demos": PAPER_DEMOS,
    }
    return {
        "dgail": gail,
        "ddpg-gail": gail,
        "ddpg-her": her,
        "ddpgfd": {**her, "demo_ratio": 1.0, "bc_weight": 0.0, "num_demos": PAPER_DEMOS},
        # PPO's own schedule; one rollout of 10k envs x 500 steps = k x 100 episodes per epoch
        "sgail": {**loop, "loop.n_envs": int(10 * k), "n_steps": 500, "loop.cycles_per_epoch": 1,
                  "disc.lr": 2e-3, "num_demos": PAPER_DEMOS},
        # not in the paper: as many actor steps per epoch as the off-policy methods make
        "bc": {**offpolicy, "num_demos": PAPER_DEMOS},
    }[method]


PAPER_PLUS = {"loop.ddpg.input_frame": "relative", "num_demos": 10_000,
              "disc.reward_form": "logit", "noise_eps": 0.1}
"""What `--preset paper-plus` changes in `--preset paper` for dgail: the smallest measured set of
departures that reaches the paper's DGAIL figures on both tasks (docs/methods.md, "--preset
paper-plus"): goal-relative inputs, 10 000 demonstrations, D's log-odds as the reward and
exploration noise 0.1 (the paper gives DGAIL no value; the preset's 0.2 is the HER
baselines')."""


def paper_plus_settings(method: str, k: float = PAPER_WORKERS) -> dict[str, Any]:
    """Config field -> value of `--preset paper-plus`: `--preset paper` with PAPER_PLUS for dgail;
    the other methods keep the paper preset (their departures were not measured)."""
    settings = paper_settings(method, k)
    return {**settings, **PAPER_PLUS} if method == "dgail" else settings


PRESETS = {"paper": paper_settings, "paper-plus": paper_plus_settings}
"""`dgail train --preset NAME`: method -> config field values, applied before the options."""


def _methods() -> dict[str, Method]:
    from dgail.algos.bc import BC
    from dgail.algos.ddpg_gail import DDPGGAIL, ddpg_gail_config
    from dgail.algos.ddpg_her import DDPGHER, HERConfig
    from dgail.algos.ddpgfd import DDPGfD, DDPGfDConfig
    from dgail.algos.dgail import DGAIL
    from dgail.algos.sgail import SGAIL

    return {m.name: m for m in [
        Method("dgail", "DDPG generator, discriminator reward, IM and action losses",
               True, DGAIL_OPTIONS, _dgail_default, DGAIL, lambda c: c.resolved()),
        Method("ddpg-her", "DDPG + HER with the env's sparse reward, no demonstrations",
               False, HER_OPTIONS, _her_default(HERConfig), lambda c, run, d: DDPGHER(c, run)),
        Method("ddpgfd", "DDPG + HER over exploration and demonstration buffers, env reward",
               True, DDPGFD_OPTIONS, _her_default(DDPGfDConfig), DDPGfD),
        Method("ddpg-gail", "GAIL with a DDPG generator only (zeta2 = zeta3 = 0)",
               True, DDPG_GAIL_OPTIONS, _ddpg_gail_default, DDPGGAIL,
               lambda c: ddpg_gail_config(c).resolved()),
        Method("sgail", "GAIL with a PPO generator (Stable-Baselines3)",
               True, SGAIL_OPTIONS, _sgail_default, SGAIL),
        Method("bc", "behaviour cloning: the actor fitted to the demonstrated actions",
               True, BC_OPTIONS, _bc_default, BC),
    ]}


METHOD_NAMES = ("dgail", "ddpg-her", "ddpgfd", "ddpg-gail", "sgail", "bc")


def get_method(name: str) -> Method:
    methods = _methods()
    if name not in methods:
        raise DgailError(f"unknown method {name!r}; choose one of {', '.join(METHOD_NAMES)}")
    return methods[name]


def _set_path(config, path: str, value):
    head, _, rest = path.partition(".")
    if rest:
        return dataclasses.replace(config, **{head: _set_path(getattr(config, head), rest, value)})
    return dataclasses.replace(config, **{head: value})


def preset_settings(preset: str, method: str) -> dict[str, Any]:
    """Config field -> value of `preset` for `method` (an unknown preset is a user error)."""
    if preset not in PRESETS:
        raise DgailError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    get_method(method)
    return PRESETS[preset](method)


def build_config(method: str, task: str, options: dict[str, Any], demos: str | None = None,
                 preset: str | None = None, n_demos: int | None = None):
    """The method's default config for `task` (or its `preset`'s, see PRESETS), with `options`
    (None values ignored) applied on top. `n_demos`, the number of demonstration episodes it
    will learn from, adds the method's few-demonstration defaults below
    few_demos_below(method, task). An option the method does not have is an error that names
    the method's options."""
    spec = get_method(method)
    config = _set_path(spec.default_config(), "loop.task", task)
    if preset is not None:
        for path, value in preset_settings(preset, method).items():
            config = _set_path(config, path, value)
        config = _set_path(config, "loop.preset", preset)
    given = {k: v for k, v in options.items() if v is not None}
    given = {**few_demo_defaults(method, task, n_demos, preset), **given}
    wrong = sorted(set(given) - set(spec.options))
    if wrong:
        flags = ", ".join("--" + k.replace("_", "-") for k in wrong)
        raise DgailError(f"{flags} does not apply to --method {method} (its options: "
                         f"{', '.join('--' + k.replace('_', '-') for k in sorted(spec.options))})")
    for key, value in given.items():
        config = _set_path(config, spec.options[key], value)
    if spec.needs_demos:
        config = dataclasses.replace(config, demos=demos)
    return spec.finalize(config)


def resume_plan(resume: str | Path, epochs: int | None = None):
    """(method, config, demos) to continue run `resume`: its saved config (with `epochs`, if
    given, as the new total) and the demonstrations it was trained on."""
    from dgail.runs import RunDir
    from dgail.loop import resumed_config

    doc = RunDir.open(resume).config()
    method = doc.get("method", "dgail")
    if method == "expert":
        raise DgailError(f"{resume}: an expert's run; continue it with "
                         f"`dgail expert train --resume {resume}`")
    spec = get_method(method)
    return method, resumed_config(resume, type(spec.default_config()), epochs), doc.get("demos")


def train(method: str, config, demos: str | Path | None = None, out: str | Path = "runs",
          run_dir: str | Path | None = None, resume: str | Path | None = None,
          callbacks: Callbacks = Callbacks(), command: str | None = None, demo_data=None):
    """Train `method` (demonstrations from an .h5 file or LeRobot directory where it needs them;
    `demo_data`: those episodes already read, TrainingPlan.demo_data); returns (run, metrics
    rows)."""
    from dgail.data import load_demos

    spec = get_method(method)
    if not spec.needs_demos:
        demo_data = None
    elif demo_data is None or resume is not None:
        if demos is None:
            raise DgailError(f"--method {method} learns from demonstrations: give --demos")
        # the first num_demos episodes only (a file holding fewer is refused by demo_replay);
        # a resumed run uses its saved config's
        num = getattr(config, "num_demos", None)
        if resume is not None:
            from dgail.runs import RunDir
            num = RunDir.open(resume).config().get("num_demos")
        demo_data = load_demos(demos, task=config.loop.task, max_episodes=num)
    if config.loop.val_demos is not None:  # checked before a run directory is made
        load_demos(config.loop.val_demos, task=config.loop.task, max_episodes=1)

    def make(cfg, run):
        return spec.make_trainer(spec.finalize(cfg), run, demo_data)

    return launch(make, config, method, out, run_dir, resume, callbacks, command)

