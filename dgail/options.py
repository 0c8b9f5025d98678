"""Every option of `dgail train`, declared once: its flag, the config field it sets, its type,
help and help panel, and the methods that take it. The CLI builds `dgail train` from OPTIONS
(dgail_cli.train_cmds), the Python API its signature (dgail.api.train), the resolver and
dgail.methods.build_config where each value goes; `dgail train --help` adds to each help the
value that will be used (dgail.explain.option_help: the methods' configs and dgail.defaults'
table). Adding an option is its declaration here and its use in the method.

A config field no option sets is in FIXED_FIELDS, with why (tests/test_options.py: every field
of every method's config is in exactly one of the two).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from dgail.errors import DgailError

METHOD_NAMES = ("dgail", "ddpg-her", "ddpgfd", "ddpg-gail", "sgail", "bc")
"""`dgail train --method`'s choices (docs/methods.md), in the order of its help."""

OFF_POLICY = ("dgail", "ddpg-her", "ddpgfd", "ddpg-gail")
"""The methods on the DDPG core (dgail.offpolicy)."""
GAIL = ("dgail", "ddpg-gail", "sgail")
"""The methods with a discriminator (dgail.discriminator)."""
DEMO_METHODS = ("dgail", "ddpgfd", "ddpg-gail", "sgail", "bc")
"""The methods that learn from demonstrations."""
DEMO_BATCHES = ("dgail", "ddpgfd", "ddpg-gail", "bc")
"""The methods that replay demonstration batches (the demo_* handling)."""
UPDATES = ("dgail", "ddpg-her", "ddpgfd", "ddpg-gail", "bc")
"""The methods with learning iterations of a minibatch (not sgail's PPO)."""
DGAIL_CORE = ("dgail", "ddpg-gail")
"""dgail and ddpg-gail (dgail with zeta2 = zeta3 = 0 and no demonstrations in the actor loss)."""

START = "Start here"
DEMOS = "Demonstrations"
METHOD = "Method"
LOOP = "Training loop"
PERFORMANCE = "Performance (the numbers do not depend on these)"
READINGS = "Paper readings (measured, used by no default or preset; docs/methods.md)"
PANELS = (START, DEMOS, METHOD, LOOP, PERFORMANCE, READINGS)
"""`dgail train --help`'s panels, in order: the dozen options most runs need first, the readings
of the paper that were measured and not kept last."""


@dataclass(frozen=True)
class Option:
    """One option of `dgail train` (and of dgail.train, dgail.resolve.resolve_training)."""

    name: str
    """Its Python name: the keyword of dgail.train and the key of build_config's options."""
    type: type
    help: str
    """What it does, without its default (the help adds the value that will be used)."""
    panel: str
    field: str | None = None
    """The config field it sets (a dotted path into the method's config), None for a run
    argument that is not a config field."""
    methods: tuple[str, ...] = METHOD_NAMES
    """The methods that take it (any other refuses it)."""
    fields: Mapping[str, str] = dataclasses.field(default_factory=dict)
    """Per method, its field where it is not `field`."""
    flag: str | None = None
    """Its CLI spelling where it is not --name-with-dashes (a bool: '--on/--off')."""
    default: Any = None
    """The CLI's default: None (not given, the method's own value is used) for every option a
    method has a default of; a run argument's own."""
    config: bool = True
    """A config option, copied onto `field` by build_config; False: an argument of the run that
    the resolver reads (method, demos, env, preset, where the run goes, --explain)."""
    unset: str = "none"
    """What its field's None means, in words (for the help)."""

    @property
    def cli_flag(self) -> str:
        """The flag (its first spelling for a bool's '--on/--off')."""
        return (self.flag or "--" + self.name.replace("_", "-")).split("/")[0]

    def field_of(self, method: str) -> str | None:
        """The config field it sets for `method`."""
        return self.fields.get(method, self.field)

    def all_fields(self) -> set[str]:
        return {f for f in (self.field, *self.fields.values()) if f is not None}


def _o(name, type_, help_text, panel, field_=None, methods=METHOD_NAMES, **kw) -> Option:
    return Option(name, type_, help_text, panel, field_, methods, **kw)


OPTIONS: tuple[Option, ...] = (
    # Start here
    _o("method", str, "dgail, ddpg-her, ddpgfd, ddpg-gail, sgail or bc (docs/methods.md).",
       START, default="dgail", config=False),
    _o("demos", Path, "Demonstrations (.h5 or LeRobot dir). Default: recorded once from the "
                      "builtin expert and cached.", START, "demos", config=False),
    _o("env", str, "Task (default: the dataset's, or push).", START, "loop.task", flag="--env",
       config=False),
    _o("num_demos", int, "Use the first N demonstration episodes.", START, "num_demos",
       DEMO_METHODS, unset="all of --demos"),
    _o("epochs", int, "Epochs of 100 episodes (n-envs x cycles); with --resume the run's own "
                      "total unless given (give more to extend it).", START, "loop.epochs"),
    _o("seed", int, "Seeds everything (networks, tasks, sampling): the same seed gives the same "
                    "numbers on CPU.", START, "loop.seed", default=0),
    _o("preset", str, "'paper': the paper's settings (section 4.2, eqs. 12-16) and the HER "
                      "baselines' schedule where it is silent (docs/methods.md); 'paper-plus': "
                      "the same with dgail's four measured departures that reach the paper's "
                      "figures (relative inputs, 10 000 demos, log-odds reward, noise 0.1); "
                      "options given beside it override it.", START, "loop.preset",
       config=False),
    _o("explain", bool, "Print the config the run would have, and each default chosen for these "
                        "inputs with its reason and evidence; train nothing.", START,
       flag="--explain", default=False, config=False),
    _o("resume", Path, "Continue the run in this directory.", START, config=False),
    _o("run_dir", Path, "The run directory itself (default: under --out).", START, config=False),
    _o("out", Path, "Where new run directories go (OUT/<method>/<task>/<stamp>-s<seed>).", START,
       default=Path("runs"), config=False),
    _o("device", str, "auto, cpu or cuda[:N]: where the networks and updates run (auto: a GPU "
                      "when torch sees one). With --resume, continues the run there.", START,
       "loop.device"),
    # Demonstrations
    _o("demo_failures", str, "'relabel' gives each demonstration that misses its goal the goal "
                             "it did reach (its final achieved goal), 'keep' leaves it as "
                             "recorded.", DEMOS, "demo_failures", DEMO_BATCHES),
    _o("demo_idle", str, "'skip' learns from no idle step (no motion, gripper unchanged) taken "
                         "before a demonstration reaches its goal, 'keep' from every step.",
       DEMOS, "demo_idle", DEMO_BATCHES),
    _o("demo_speed", str, "'contract' makes each two demonstration steps one (the same states, "
                          "the two motions added), 'scale' multiplies every motion by one factor "
                          "per file so that its typical command (the median before the goal) "
                          "becomes the arm's largest, 'keep' as recorded.", DEMOS, "demo_speed",
       DEMO_BATCHES),
    _o("demo_rotate", str, "Turn each sampled demo pair about the vertical axis through its "
                           "block: 'c4' (quarter turns), 'so2' (any angle) or 'none'.", DEMOS,
       "demo_rotate", DEMO_BATCHES),
    _o("demo_relabel", float, "P(a demo pair's goal is replaced by one achieved later in the "
                              "same demo): expert relabelling.", DEMOS, "demo_relabel",
       DEMO_BATCHES, unset="HER's future probability, 0.8"),
    _o("demo_ratio", float, "Demo samples per exploration sample.", DEMOS, "demo_ratio",
       ("dgail", "ddpgfd", "ddpg-gail")),
    _o("val_demos", Path, "Held-out demonstrations (e.g. from `dgail demos split`): each epoch "
                          "the policy's action error and D's output on them and on training "
                          "demos (val/* in metrics.csv).", DEMOS, "loop.val_demos"),
    # Method
    _o("zeta1", float, "Weight of -Q in the actor loss.", METHOD, "zeta1", DGAIL_CORE),
    _o("zeta2", float, "Weight of the IM loss -log D(s, mu(s)).", METHOD, "zeta2", ("dgail",)),
    _o("zeta3", float, "Weight of the action loss.", METHOD, "zeta3", ("dgail",)),
    _o("bc_weight", float, "Weight of a BC loss on demo rows.", METHOD, "bc_weight",
       ("dgail", "ddpgfd")),
    _o("q_filter", bool, "BC only where Q prefers the demo action.", METHOD, "bc_q_filter",
       ("dgail", "ddpgfd"), fields={"ddpgfd": "q_filter"}, flag="--q-filter/--no-q-filter"),
    _o("pretrain_steps", int, "Behaviour-cloning steps on the demos before epoch 0 (no env "
                              "interaction).", METHOD, "pretrain_steps", ("dgail",)),
    _o("success_reward", float, "Weight of a success bonus, a classifier of the demos' next "
                                "states by their recorded per-step success, added to D's reward "
                                "(0: off).", METHOD, "success_reward", DGAIL_CORE),
    _o("success_inputs", str, "What the success bonus's classifier reads: 'state' (s'|g) or "
                              "'goals' (the gap between the achieved goal and the goal only; "
                              "then it also pays rows with relabelled goals, --gen-relabel).",
       METHOD, "success_inputs", DGAIL_CORE),
    _o("self_demos", float, "Share of each demo batch drawn from the generator's own episodes "
                            "that the success bonus's classifier judges successful (a growing "
                            "expert set; needs --success-reward; 0: off).", METHOD, "self_demos",
       DGAIL_CORE),
    _o("self_demos_keep", int, "Draw --self-demos from the newest N episodes judged successful "
                               "only (0: all still in the replay).", METHOD, "self_demos_keep",
       DGAIL_CORE),
    _o("noise", float, "Gaussian exploration noise std.", METHOD, "noise_eps", OFF_POLICY),
    _o("random_eps", float, "P(uniform random action).", METHOD, "random_eps", OFF_POLICY),
    _o("reward_form", str, "D's reward: d, -log(1-d), logit or logit-std (standardised per "
                           "batch).", METHOD, "disc.reward_form", GAIL),
    _o("input_frame", str, "Network inputs: 'absolute' (as the env gives them) or 'relative' "
                           "(goal as an offset from the object, no absolute positions; "
                           "translation-invariant).", METHOD, "loop.ddpg.input_frame"),
    _o("disc_lr", float, "Discriminator learning rate.", METHOD, "disc.lr", GAIL),
    _o("disc_updates", int, "N_d: D steps per iteration (sgail: per rollout).", METHOD,
       "disc_updates", GAIL),
    _o("updates", int, "N: learning iterations per cycle.", METHOD, "updates_per_cycle",
       UPDATES),
    _o("batch_size", int, "Samples from each buffer.", METHOD, "batch_size", UPDATES),
    _o("polyak", float, "Target update: 1 - delta.", METHOD, "loop.ddpg.polyak", OFF_POLICY),
    _o("norm_clip", float, "Clip normalised inputs at +-this many std (the HER baselines use 5, "
                           "docs/RESULTS.md section 2.2.7).", METHOD, "loop.ddpg.norm_clip"),
    _o("target_updates", str, "Soft target updates once per 'episode' or per 'cycle'.", METHOD,
       "target_updates", DGAIL_CORE),
    _o("im_rows", str, "IM loss over 'demos' rows, 'all' actor rows or 'exploration'.", METHOD,
       "im_rows", ("dgail",)),
    _o("actor_on_demos", bool, "Actor loss on both halves or exploration only (eq. 16).",
       METHOD, "actor_on_demos", ("dgail",), flag="--actor-on-demos/--actor-on-exploration"),
    _o("her_k", int, "HER relabelled goals per real goal.", METHOD, "her_k",
       ("ddpg-her", "ddpgfd")),
    _o("n_steps", int, "PPO rollout steps per env.", METHOD, "n_steps", ("sgail",)),
    # Training loop
    _o("n_envs", int, "Parallel envs = episodes per cycle.", LOOP, "loop.n_envs"),
    _o("cycles", int, "Cycles per epoch.", LOOP, "loop.cycles_per_epoch"),
    _o("test_episodes", int, "Evaluation episodes per epoch.", LOOP, "loop.test_episodes"),
    _o("snapshot_every", int, "Keep every N-th epoch's policy as checkpoints/epoch-<row> (0: "
                              "none).", LOOP, "loop.snapshot_every"),
    _o("buffer_episodes", int, "Replay capacity in episodes.", LOOP, "loop.buffer_episodes"),
    _o("until_success", float, "Stop once the monitor's success EWMA is >= this for --patience "
                               "epochs in a row (0: off).", LOOP, "loop.until_success",
       unset="off"),
    _o("patience", int, "Epochs in a row for --until-success.", LOOP, "loop.patience"),
    # Performance
    _o("threads", int, "torch CPU threads for the updates (0: as many as the cores other "
                       "processes leave free, re-measured as it runs).", PERFORMANCE,
       "loop.threads"),
    _o("workers", int, "Processes stepping the envs.", PERFORMANCE, "loop.workers"),
    _o("compile_updates", bool, "Each learning iteration as one torch.compile graph (10 s to 2 "
                                "min of compilation at the start).", PERFORMANCE, "loop.ddpg.compile_updates",
       OFF_POLICY, flag="--compile/--no-compile"),
    _o("matmul_dtype", str, "float32, bfloat16, or auto.", PERFORMANCE, "loop.ddpg.matmul_dtype",
       OFF_POLICY),
    # Paper readings
    _o("reward_action", str, "'policy': r = D(s, mu(s)) (eq. 15); 'stored': D(s, a).", READINGS,
       "reward_action", DGAIL_CORE),
    _o("disc_gen_action", str, "D's generator pairs (eq. 12): 'stored' (the replayed, noisy "
                               "action) or 'policy' (s, mu(s)), detached, or 'demo-states' "
                               "(s_demo, mu(s_demo)): the policy's action at the "
                               "demonstration's own states.", READINGS, "disc_gen_action",
       DGAIL_CORE),
    _o("minibatch_per", str, "'iteration': a fresh minibatch and reward in each of the N "
                             "iterations; 'cycle': Algorithm 1's steps 11-13 read literally, one "
                             "minibatch and its eq. (15) reward per cycle, reused by the N "
                             "iterations (eager updates only).", READINGS, "minibatch_per",
       DGAIL_CORE),
    _o("log_eps", float, "-log D with D clipped to eps..1-eps (no gradient where D < eps; "
                         "float32 code of the paper's era); 0 = exact softplus.", READINGS,
       "disc.log_eps", GAIL),
    _o("grad_penalty", float, "R1 gradient penalty on D at demo pairs (0: off).", READINGS,
       "disc.grad_penalty", GAIL),
    _o("pu_prior", float, "Positive-unlabelled D: the share of generator pairs taken as "
                          "expert-like (0: eq. 12).", READINGS, "disc.pu_prior", GAIL),
    _o("reward_clip", float, "Clip the reward from D to [-c, c] (0: off).", READINGS,
       "disc.reward_clip", GAIL),
    _o("disc_input_noise", float, "Std of Gaussian noise on D's training inputs (normalised s|g "
                                  "and action; 0: off).", READINGS, "disc.input_noise", GAIL),
    _o("disc_sees", str, "What D judges: 'state-action' (D(s|g, a) as eq. 12) or 'state' "
                         "(D(s|g): the action input held at zero, a state-only reward).",
       READINGS, "disc.sees", GAIL),
    _o("gen_relabel", float, "The same 'future' relabelling of the generator's transitions for D "
                             "and the critic.", READINGS, "gen_relabel", DGAIL_CORE),
    _o("action_loss_mean", str, "'policy' (batch mean of mu) or 'stored'.", READINGS,
       "action_loss_mean", ("dgail",)),
)

FIXED_FIELDS: dict[str, str] = {
    "loop.ewma_beta": "the monitor's EWMA weight (eq. 17, the paper's 0.9)",
    "loop.ddpg.gamma": "the method's own (0.98, as the paper and the HER baselines)",
    "loop.ddpg.lr_actor": "the method's own (1e-3, section 4.2); `dgail fork --lr-actor`",
    "loop.ddpg.lr_critic": "the method's own (1e-3, section 4.2); `dgail fork --lr-critic`",
    "loop.ddpg.adam_betas": "the method's own ((0.9, 0.99), section 4.2)",
    "loop.ddpg.hidden": "the networks' shape (3 x 256, as the paper)",
    "loop.ddpg.clip_obs": "the observation clip before normalising (the HER baselines' 200)",
    "loop.ddpg.norm_eps": "the normaliser's floor on the std",
    "loop.ddpg.target_clip": "filled from the reward's range (DGAILConfig.resolved)",
    "disc.adam_betas": "the discriminator's optimiser ((0.9, 0.99) under --preset paper)",
    "disc.hidden": "the discriminator's shape",
    "rollouts_per_cycle": "the HER methods' rollouts per cycle (1: equal work to dgail)",
    "action_l2": "the HER baselines' action penalty",
    "ppo_batch_size": "sgail's PPO schedule (SB3's)",
    "ppo_epochs": "sgail's PPO schedule (SB3's)",
    "learning_rate": "sgail's PPO learning rate (SB3's 3e-4)",
    "gae_lambda": "sgail's PPO schedule (SB3's)",
    "ent_coef": "sgail's PPO schedule (SB3's)",
    "disc_batch": "sgail's discriminator batch per step",
}
"""Config fields that no option of `dgail train` sets, and why: the method's (or --preset's)
value, or one filled in from other fields."""

BY_NAME: dict[str, Option] = {o.name: o for o in OPTIONS}


def get_option(name: str) -> Option:
    if name not in BY_NAME:
        raise DgailError(f"unknown option {name!r} of dgail train")
    return BY_NAME[name]


def config_options(method: str) -> dict[str, str]:
    """Option name -> the config field it sets, for the options `method` takes."""
    return {o.name: o.field_of(method) for o in OPTIONS if o.config and method in o.methods}


def run_arguments() -> tuple[str, ...]:
    """`dgail train`'s arguments that are not config options."""
    return tuple(o.name for o in OPTIONS if not o.config)


def flag_of(name: str) -> str:
    """The CLI flag of option `name` (`--name-with-dashes` for a name no option has)."""
    return BY_NAME[name].cli_flag if name in BY_NAME else "--" + name.replace("_", "-")


def panels() -> dict[str, tuple[str, ...]]:
    """Panel -> its options, in PANELS' order and the declarations' order."""
    return {p: tuple(o.name for o in OPTIONS if o.panel == p) for p in PANELS}
