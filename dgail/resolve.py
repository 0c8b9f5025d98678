"""From what a user gave `dgail train` (or `dgail.train`) to the config a run is made with, and
the list of what was chosen for them and why: the rows of dgail.defaults' table that apply (the
early stop, the builtin demonstrations' number, the matmul dtype, the few-demonstration and
demonstration-quality defaults) and notes on the inputs. The CLI prints the choices (all of
them, with the config, under --explain: dgail.explain); the Python API takes the same path, so
the same inputs give the same config.json either way.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import dgail.defaults as defaults
from dgail.defaults import (Choice, Inputs, apply, eager_note, failed_demos_note,
                            success_labels_note)
from dgail.methods import build_config, default_demos, default_demos_path, get_method, resume_plan
from dgail.options import run_arguments
from dgail.presets import preset_settings
from dgail.success import check_success_labels


@dataclass
class TrainingPlan:
    """What a training will be: its method, config, demonstrations, and the choices made."""

    method: str
    config: Any
    demos: Path | None
    resume: Path | None = None
    chosen: list[Choice] = field(default_factory=list)
    """What was chosen for the user (a row of dgail.defaults' table that applied) or noted on
    the inputs, in order, each with its reason and evidence."""
    demo_data: Any = None
    """The demonstrations as read for the checks of their quality (the episodes the run learns
    from), for `dgail.methods.train` to use instead of reading the file again; None: not read."""
    given: dict[str, Any] = field(default_factory=dict)
    """The options the user gave (by their dgail.options names)."""

    @property
    def choices(self) -> list[str]:
        """One line per choice said as the training starts (a default that depends on the
        inputs), each naming the option that changes it."""
        return [c.line for c in self.chosen if c.said]


def builtin_demo_file(task: str, wanted: int | None) -> tuple[int, str]:
    """How many episodes of the builtin expert to record (or find cached) for `wanted` of them,
    and a line saying so: fewer than the default are recorded alone unless the default file is
    already cached (its first episodes are the same)."""
    n = defaults.DEFAULT_NUM_DEMOS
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


def resolve_training(method: str = "dgail", demos: str | Path | None = None,
                     env: str | None = None, preset: str | None = None,
                     resume: str | Path | None = None,
                     say: Callable[[str], None] = lambda line: None,
                     on_record: Callable[[int], Callable] | None = None,
                     **options: Any) -> TrainingPlan:
    """The plan of `dgail train` with these arguments (`options` by their dgail.options names,
    e.g. epochs=100, zeta2=5.0, num_demos=100; None = not given), each choice said (its line
    passed to `say`) as it is made: the rows of dgail.defaults' table that apply, in its order.
    Without `demos` a method that needs them gets the builtin expert's, recorded on first use:
    `on_record(n)` may return an on_batch(kept, tried, ok) callback for the recording's progress
    (its `stop()`, if it has one, is called when the recording ends)."""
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
    chosen: list[Choice] = []
    unsaid: list[str] = []  # said once the inputs are checked (or before a recording starts)

    def choose(choice: Choice) -> None:
        chosen.append(choice)
        if choice.said:
            unsaid.append(choice.line)

    def say_chosen(choice: Choice | None = None) -> None:
        if choice is not None:
            choose(choice)
        for line in unsaid:
            say(line)
        unsaid.clear()

    options = {k: str(v) if isinstance(v, Path) else v for k, v in options.items()
               if k not in run_arguments()}
    if options.get("matmul_dtype") == "auto":  # chosen for the machine (the table's row)
        options["matmul_dtype"] = None
    given = {k: v for k, v in options.items() if v is not None}
    options["device"] = resolve_device(device, cuda_ok=method != "sgail")
    inputs = Inputs(method, env, preset, options, demos)
    apply("inputs", inputs, choose)  # the early stop, the builtin demos' number, the matmuls
    if inputs.options.get("until_success") == 0:
        inputs.options["until_success"] = None  # --until-success 0: off
    if spec.needs_demos and demos is None:
        wanted = inputs.options.get("num_demos")
        if wanted is None and preset is not None:
            wanted = preset_settings(preset, method).get("num_demos")
        demos = builtin_demos(env or "push", wanted, lambda line: say_chosen(Choice(line)),
                              on_record)
    task = env or (load_demos(demos, max_episodes=1).task if demos is not None else "push")
    data = None
    if spec.needs_demos and demos is not None:  # how many episodes it will learn from
        inputs.n_demos = inputs.options.get("num_demos") or count_episodes(demos)
    inputs.task, inputs.demos = task, demos
    judged = spec.needs_demos and demos is not None and preset is None \
        and "demo_failures" in spec.options  # the data rows judge the demonstrations
    if judged:
        data = load_demos(demos, task=task, max_episodes=inputs.n_demos)
        if inputs.options.get("success_reward"):  # refused before the count rows are said
            check_success_labels(data.is_success, demos, data.n_episodes)
    apply("count", inputs, choose)  # the few-demonstration rows
    if judged:
        if data.attrs.get("success_metadata") == SUCCESS_FROM_STEPS:
            choose(Choice(f"{demos}: no success metadata: each episode's success is its last "
                          f"step's is_success ({int(data.success.sum())} of {data.n_episodes} "
                          f"successful)"))
        inputs.data = data
        apply("data", inputs, choose)  # judged from the demonstrations themselves
        note = failed_demos_note(data, inputs.options.get("demo_failures") or "keep")
        if note:
            choose(Choice(note))
        note = success_labels_note(inputs)
        if note:
            choose(Choice(note))
    apply("length", inputs, choose)  # the compiled iteration, once the length is known
    note = eager_note(inputs)
    if note:
        choose(Choice(note))
    config = build_config(method, task, inputs.options, demos=str(demos) if demos else None,
                          preset=preset, n_demos=inputs.n_demos)
    say_chosen()
    return TrainingPlan(method, config, Path(demos) if demos else None, None, chosen, data,
                        given)
