"""Library entry points for `dgail train --method M`: one registry of methods, one way to build
their configs from options, one launcher. Every method writes the same run directory.

The options are declared in dgail.options, the defaults chosen from the inputs in dgail.defaults'
table, the presets in dgail.presets; what a user gives becomes a config in dgail.resolve."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from dgail.defaults import DEFAULT_NUM_DEMOS, few_demo_defaults
from dgail.errors import DgailError
from dgail.loop import Callbacks, LoopConfig, launch
from dgail.options import METHOD_NAMES, config_options, flag_of
from dgail.presets import preset_settings


def demo_cache_dir() -> Path:
    root = os.environ.get("DGAIL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "dgail")
    return Path(root) / "demos"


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
    default_config: Callable[[], Any]
    """Its config for `dgail train` before the options (the defaults chosen from the inputs
    are dgail.defaults')."""
    make_trainer: Callable[[Any, Any, Any], Any]
    finalize: Callable[[Any], Any] = lambda config: config
    """Applied after the options (e.g. DGAIL's target clip, DDPG-GAIL's fixed zetas)."""

    @property
    def options(self) -> dict[str, str]:
        """Option -> the config field it sets, for the options this method takes
        (dgail.options)."""
        return config_options(self.name)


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


def _methods() -> dict[str, Method]:
    from dgail.algos.bc import BC
    from dgail.algos.ddpg_gail import DDPGGAIL, ddpg_gail_config
    from dgail.algos.ddpg_her import DDPGHER, HERConfig
    from dgail.algos.ddpgfd import DDPGfD, DDPGfDConfig
    from dgail.algos.dgail import DGAIL
    from dgail.algos.sgail import SGAIL

    return {m.name: m for m in [
        Method("dgail", "DDPG generator, discriminator reward, IM and action losses",
               True, _dgail_default, DGAIL, lambda c: c.resolved()),
        Method("ddpg-her", "DDPG + HER with the env's sparse reward, no demonstrations",
               False, _her_default(HERConfig), lambda c, run, d: DDPGHER(c, run)),
        Method("ddpgfd", "DDPG + HER over exploration and demonstration buffers, env reward",
               True, _her_default(DDPGfDConfig), DDPGfD),
        Method("ddpg-gail", "GAIL with a DDPG generator only (zeta2 = zeta3 = 0)",
               True, _ddpg_gail_default, DDPGGAIL,
               lambda c: ddpg_gail_config(c).resolved()),
        Method("sgail", "GAIL with a PPO generator (Stable-Baselines3)",
               True, _sgail_default, SGAIL),
        Method("bc", "behaviour cloning: the actor fitted to the demonstrated actions",
               True, _bc_default, BC),
    ]}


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


def build_config(method: str, task: str, options: dict[str, Any], demos: str | None = None,
                 preset: str | None = None, n_demos: int | None = None):
    """The method's default config for `task` (or its `preset`'s, dgail.presets), with
    `options` (by their dgail.options names; None values ignored) applied on top. `n_demos`, the
    number of demonstration episodes it will learn from, adds the table's few-demonstration
    defaults (dgail.defaults.few_demo_defaults). An option the method does not take is an error
    that names the method's options."""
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
        flags = ", ".join(flag_of(k) for k in wrong)
        raise DgailError(f"{flags} does not apply to --method {method} (its options: "
                         f"{', '.join(sorted(flag_of(k) for k in spec.options))})")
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

