"""From what a user gave `dgail train` (or `dgail.train`) to the config a run is made with, and
the list of what was chosen for them and why: the early stop, the builtin demonstrations and how
many, the matmul dtype, the few-demonstration defaults. The CLI prints the choices; the Python
API takes the same path, so the same inputs give the same config.json either way.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import dgail.methods as methods
from dgail.methods import (build_config, default_demos, failed_demos_note,
                           default_demos_path, default_num_demos, demo_quality_defaults,
                           early_stop, few_demo_defaults, few_demos_below, get_method,
                           preset_settings, resume_plan, SUCCESS_BONUS_EPOCHS)

NOT_OPTIONS = ("method", "demos", "env", "out", "run_dir", "resume", "preset")
"""`dgail train`'s arguments that are not config options."""


@dataclass
class TrainingPlan:
    """What a training will be: its method, config, demonstrations, and the choices made."""

    method: str
    config: Any
    demos: Path | None
    resume: Path | None = None
    choices: list[str] = field(default_factory=list)
    """One line per choice made for the user (a default that depends on the inputs), each
    naming the option that changes it."""
    demo_data: Any = None
    """The demonstrations as read for the checks of their quality (the episodes the run learns
    from), for `dgail.methods.train` to use instead of reading the file again; None: not read."""


def builtin_demo_file(task: str, wanted: int | None) -> tuple[int, str]:
    """How many episodes of the builtin expert to record (or find cached) for `wanted` of them,
    and a line saying so: fewer than the default are recorded alone unless the default file is
    already cached (its first episodes are the same)."""
    n = methods.DEFAULT_NUM_DEMOS
    if wanted is not None and wanted < n and not default_demos_path(task, n).exists():
        n = wanted
    first = f"the first {wanted} of " if wanted is not None and wanted < n else ""
    return n, (f"demonstrations for {task}: {first}{n} episodes of the builtin expert "
               f"(recorded on first use, then cached)")


def builtin_demos(task: str, wanted: int | None, say: Callable[[str], None] = lambda line: None,
                  on_record: Callable[[int], Callable] | None = None) -> Path:
    """The builtin expert's demonstrations for `task` (dgail.methods.default_demos): the file
    builtin_demo_file picks for `wanted` episodes, its line passed to `say`, recorded on first
    use with `on_record(n)`'s on_batch(kept, tried, ok) callback if given (its `stop()`, if it
    has one, called when the recording ends)."""
    n, line = builtin_demo_file(task, wanted)
    say(line)
    on_batch = on_record(n) if on_record is not None else None
    try:
        return Path(default_demos(task, n, on_batch=on_batch))
    finally:
        getattr(on_batch, "stop", lambda: None)()


SUCCESS_BONUS_CLASHES = (("demo_relabel", "--demo-relabel"),)
"""The options the success bonus does not combine with (DGAILConfig refuses them): where the
user gives one, the bonus's default is left out and that is said."""


def resolve_training(method: str = "dgail", demos: str | Path | None = None,
                     env: str | None = None, preset: str | None = None,
                     resume: str | Path | None = None,
                     say: Callable[[str], None] = lambda line: None,
                     on_record: Callable[[int], Callable] | None = None,
                     **options: Any) -> TrainingPlan:
    """The plan of `dgail train` with these arguments (`options` by the CLI's names, e.g.
    epochs=100, zeta2=5.0, num_demos=100; None = not given), each choice also passed to `say`
    as it is made. Without `demos` a method that needs them gets the builtin expert's, recorded
    on first use: `on_record(n)` may return an on_batch(kept, tried, ok) callback for the
    recording's progress (its `stop()`, if it has one, is called when the recording ends)."""
    from dgail.data import count_episodes, load_demos
    from dgail.data.hdf5 import SUCCESS_FROM_STEPS
    from dgail.device import resolve_device

    device, threads, epochs = options.get("device"), options.get("threads"), options.get("epochs")
    if resume is not None:  # the run's own config; epochs (a new total), device, threads
        method, config, saved = resume_plan(resume, epochs)
        if device is not None:
            config = replace(config, loop=replace(
                config.loop, device=resolve_device(device, cuda_ok=method != "sgail")))
        if threads is not None:
            config = replace(config, loop=replace(config.loop, threads=threads))
        demos = demos if demos is not None else (Path(saved) if saved else None)
        return TrainingPlan(method, config, Path(demos) if demos else None, Path(resume))
    spec = get_method(method)
    choices: list[str] = []

    def choose(line: str) -> None:
        choices.append(line)
        say(line)

    options = {k: str(v) if isinstance(v, Path) else v for k, v in options.items()
               if k not in NOT_OPTIONS}
    options["device"] = resolve_device(device, cuda_ok=method != "sgail")
    given = options.pop("until_success", None)
    until = early_stop(method, preset, epochs, given)
    if given is None and until is not None:
        choose(f"stops early once the monitor's success EWMA is >= {until:g} for "
                       f"{options.get('patience') or 3} epochs in a row (--until-success 0: "
                       f"off; docs/methods.md)")
    if until is not None:
        options["until_success"] = until
    num_demos = options.get("num_demos")
    if spec.needs_demos and demos is None:
        wanted = num_demos
        if wanted is None and preset is not None:
            wanted = preset_settings(preset, method).get("num_demos")
        if wanted is None:  # the method's own number, from a cached file of more if any
            wanted = num_demos = options["num_demos"] = default_num_demos(method)
        demos = builtin_demos(env or "push", wanted, choose, on_record)
    task = env or (load_demos(demos, max_episodes=1).task if demos is not None else "push")
    if options.get("matmul_dtype") in (None, "auto") and "matmul_dtype" in spec.options:
        from dgail.offpolicy import best_matmul_dtype

        options["matmul_dtype"] = best_matmul_dtype()
    elif options.get("matmul_dtype") == "auto":
        options["matmul_dtype"] = None
    n_demos, data = None, None
    if spec.needs_demos and demos is not None:  # how many episodes it will learn from
        n_demos = num_demos or count_episodes(demos)
    for key, value in few_demo_defaults(method, task, n_demos, preset).items():
        if options.get(key) is None:
            choose(f"{n_demos} demonstrations (fewer than "
                           f"{few_demos_below(method, task)}): --{key.replace('_', '-')} "
                           f"{value} (docs/methods.md)")
    if spec.needs_demos and demos is not None and preset is None \
            and "demo_failures" in spec.options:
        data = load_demos(demos, task=task, max_episodes=n_demos)
        if data.attrs.get("success_metadata") == SUCCESS_FROM_STEPS:
            choose(f"{demos}: no success metadata: each episode's success is its last step's "
                   f"is_success ({int(data.success.sum())} of {data.n_episodes} successful)")
        for key, value, why in demo_quality_defaults(method, data, preset):
            if options.get(key) is not None:
                continue  # the user's value wins
            if key == "success_reward":
                if options.get("demo_failures") == "relabel":
                    continue  # relabelled, the demonstrations no longer miss their goals
                clash = [flag for option, flag in SUCCESS_BONUS_CLASHES if options.get(option)]
                if clash:
                    choose(f"{why.split(': ')[0]}, but {' and '.join(clash)} do not combine "
                           f"with the success bonus: trained without it (docs/methods.md)")
                    continue
            options[key] = value
            choose(f"{why} (docs/methods.md)")
            if key == "success_reward" and epochs is None:
                options["epochs"] = SUCCESS_BONUS_EPOCHS
                choose(f"with the success bonus a run is on its plateau by epoch "
                       f"{SUCCESS_BONUS_EPOCHS}: --epochs {SUCCESS_BONUS_EPOCHS} (--epochs N: "
                       f"another length; docs/methods.md)")
        note = failed_demos_note(data, options.get("demo_failures") or "keep")
        if note:
            choose(note)
    config = build_config(method, task, options, demos=str(demos) if demos else None,
                          preset=preset, n_demos=n_demos)
    return TrainingPlan(method, config, Path(demos) if demos else None, None, choices, data)
