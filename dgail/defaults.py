"""The defaults `dgail train` chooses from what it is given: one table, DEFAULTS, of rows (the
methods, the option, its value, the condition on the inputs or the data, the evidence in docs/).

A row applies where its condition holds and the user did not give the option (their value wins);
under a --preset only the rows marked `with_preset` do. dgail.resolve.resolve_training applies
the rows in the table's order as what they look at becomes known: the arguments ('inputs'), the
number of demonstrations and the task ('count'), the demonstrations themselves ('data'); each
choice is said with its reason and evidence (`dgail train --explain` lists them, the silent ones
too), and `dgail train --help` shows each option's conditional defaults from here
(dgail.explain). A method's fixed defaults are its config's (dgail.methods' registry).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, Callable, Iterator

from dgail.options import DEMO_METHODS, OFF_POLICY, flag_of

DEFAULT_UNTIL_SUCCESS = 0.95
"""`dgail train` (dgail) without --epochs or --preset stops once the monitor's success EWMA has
been >= this for LoopConfig.patience (3) epochs in a row."""

DEFAULT_NUM_DEMOS = 10_000
"""Episodes `dgail train` records from the builtin expert when no --demos is given, for the
methods without an entry in METHOD_NUM_DEMOS."""
METHOD_NUM_DEMOS = {"dgail": 1000}
"""Per method, the builtin expert's episodes it learns from when no --demos is given. dgail: 1000
push demonstrations at its defaults for that many (FEW_DEMOS) gave 96.0-97.8 % held-out after 3-6
epochs (2 seeds; the defaults on 10 000: 97.4-99.0 %), 1000 pick-and-place 99.0 % after 3
(docs/RESULTS.md section 2.0), and recording 1000 takes about a minute instead of nine."""

FEW_DEMOS = {"dgail": 1000, ("dgail", "push"): 10_000, "bc": 1000}
"""A method trained on fewer demonstration episodes than this takes its few-demonstration rows
too; a (method, task) entry wins over the method's. dgail on push: below 10 000, since with 1000
push demonstrations the defaults of 10 000 plateau at ~0.91 per epoch (90.6 % held-out) and these
reach 96.0-97.8 % (docs/RESULTS.md section 2); on pick-and-place 1000 demonstrations keep the
defaults of 10 000 (99.0 %; these gave 97.0 %)."""

IDLE_SHARE = 0.05
"""Skip idle steps when at least this share of the steps are idle before the goal is reached
(the keyboard-style demonstrator: 16 %; the builtin expert: 0.04 %)."""
SLOW_COMMAND = 0.75
"""Move demonstrations at the arm's full speed when their typical motion command
(dgail.data.imperfect.motion_command) is at most this share of the largest (the keyboard-style
demonstrator: 0.5; the builtin expert: 0.98; the expert with action noise 0.3: 0.96), where a row
names a demo_speed. None does: on the keyboard-style demonstrations both transforms (scale,
contract) made the cloned policy worse (docs/methods.md)."""
FAILED_SHARE = 0.05
"""Add the success bonus (or relabel failed demonstrations, where a row names a demo_failures)
when at least this share of the episodes failed (the keyboard-style demonstrator: 22 %; the
builtin expert's recordings: 0.2 % of 1000, 0.4 % of 10 000, left as recorded: their runs were
measured so)."""
SUCCESS_REWARD_TASKS = ("push",)
"""The tasks on which the success bonus is a default (where it was measured to help: push, from
the keyboard-style demonstrator's and the weaker expert's files). On pick-and-place, from the
keyboard-style demonstrator's 100 episodes (80 % successful), it held 78.8 % after 20 epochs
against the defaults' 79.8 % after 40 (seed 0; section 7.5): no gain measured, so there it is an
option."""
SUCCESS_BONUS = 20.0
"""The success bonus's weight where it is a default (dgail.success)."""
SUCCESS_BONUS_EPOCHS = 20
"""`dgail train`'s length where it adds the success bonus by default and no --epochs is given
(instead of the 50 of LoopConfig; the early stop at DEFAULT_UNTIL_SUCCESS stays): those runs are on
their plateau by then: from the keyboard-style demonstrator's 100 push episodes the last checkpoint
held 90.8 % after 20 epochs and 89.0 % after 40 (seed 0; seed 1 90.4 % after 20), from the weaker
expert's 63.8 / 68.2 % after 20 and 62.8 / 68.0 % after 40 (seeds 0 / 1), where 50 epochs
take 45-60 minutes on a 2-core CPU (docs/results/exp5-demo-quality, section 7.5)."""

COMPILE_EPOCHS = 20
"""The off-policy methods' learning iteration runs compiled (`--compile`, dgail.fused) by default
in runs of at least this many epochs, where a C++ compiler is found: on a 2-core AMD EPYC with
AVX-512 a compiled epoch of the keyboard-style push file's defaults took 28.0 s against 34.0 s
eager, the compilation ~13 s in epoch 0, so that 5 epochs already took 0.953x as long end to end
and a 20-epoch run with the success bonus 0.96x beside another run (docs/results/bench, 11.6)."""

STAGES = ("inputs", "count", "data", "length")
"""When a condition can be judged: from the arguments alone; once the number of demonstrations
and the task are known; once the demonstrations are read; once the run's length is known (every
row above applied)."""


def few_demos_below(method: str, task: str) -> int:
    """The number of demonstrations below which `method` on `task` takes its few-demonstration
    rows."""
    return FEW_DEMOS.get((method, task), FEW_DEMOS.get(method, 0))


class Inputs:
    """What a condition looks at: the method, task and preset, the options so far (given by the
    user, or chosen by the rows above), the number of demonstrations and, where read, the
    demonstrations; the figures the data conditions need, computed on first use."""

    def __init__(self, method: str, task: str | None = None, preset: str | None = None,
                 options: dict[str, Any] | None = None, demos=None, n_demos: int | None = None,
                 data=None):
        self.method, self.task, self.preset = method, task, preset
        self.options = {k: v for k, v in (options or {}).items() if v is not None}
        self.given = set(self.options)
        """The options the user gave (the rows leave them alone)."""
        self.chosen: dict[str, Any] = {}
        """The options chosen by the rows so far."""
        self.demos, self.n_demos, self.data = demos, n_demos, data

    @cached_property
    def threshold(self) -> float:
        from dgail.envs import success_threshold
        return success_threshold(self.data.task)

    @cached_property
    def failed(self) -> int:
        """Episodes that miss their goal at the last step (judged from the goals)."""
        from dgail.data.imperfect import failed_episodes
        return int(failed_episodes(self.data, self.threshold).sum())

    @cached_property
    def idle(self) -> float:
        """The share of the steps that are idle before the goal is reached."""
        from dgail.data.imperfect import moving_steps
        return 1.0 - float(moving_steps(self.data, self.threshold).mean())

    @cached_property
    def recorded_success(self) -> float:
        """The recorded per-step success, averaged."""
        import numpy as np
        return float(np.mean(self.data.is_success)) if self.data.n_episodes else 0.0

    @cached_property
    def command(self) -> float:
        """The typical motion command, as a share of the largest (motion_command)."""
        from dgail.data.imperfect import motion_command
        return motion_command(self.data, self.threshold)


@dataclass(frozen=True)
class When:
    """A row's condition: in words (for --help and --explain), the stage it is judged at, and
    the test, which returns the figures its line names where it holds and None where not."""

    text: str
    stage: str
    test: Callable[[Inputs], dict[str, Any] | None]


def _without_length(i: Inputs):
    return {"patience": i.options.get("patience") or 3} if "epochs" not in i.options else None


def _builtin_demos(i: Inputs):
    if i.demos is not None:
        return None
    if i.preset is not None:
        from dgail.presets import preset_settings
        if "num_demos" in preset_settings(i.preset, i.method):
            return None  # the preset's number
    return {}


def _few(i: Inputs):
    if i.n_demos is None or i.task is None:
        return None
    below = few_demos_below(i.method, i.task)
    return {"n_demos": i.n_demos, "below": below} if i.n_demos < below else None


def _every(i: Inputs):
    return "all" if i.failed == i.data.n_episodes else f"{i.failed} of"


def _failing(i: Inputs):
    n = i.data.n_episodes
    return {"failed": i.failed, "n": n, "every": _every(i)} if i.failed >= FAILED_SHARE * n \
        else None


def _idle(i: Inputs):
    return {"idle": 100 * i.idle} if i.idle >= IDLE_SHARE else None


def _bonus(i: Inputs):
    figures = _failing(i)
    if (figures is None or i.data.task not in SUCCESS_REWARD_TASKS
            or not 0.0 < i.recorded_success < 1.0
            or i.options.get("demo_failures") == "relabel"):  # relabelled, none misses its goal
        return None
    return figures


def _slow(i: Inputs):
    return {"command": 100 * i.command, "factor": 1 / i.command} \
        if 0.0 < i.command <= SLOW_COMMAND else None


MACHINE = When("chosen for the CPU", "inputs", lambda i: {})
WITHOUT_LENGTH = When("without --epochs or --preset", "inputs", _without_length)
BUILTIN_DEMOS = When("without --demos (the builtin expert's)", "inputs", _builtin_demos)
FEW = When("with fewer than FEW_DEMOS demonstrations", "count", _few)
IDLE = When(f"where {100 * IDLE_SHARE:.0f} % or more of the demonstrations' steps are idle "
            f"before their goal", "data", _idle)
FAILING = When(f"where {100 * FAILED_SHARE:.0f} % or more of the demonstrations miss their goal",
               "data", _failing)
BONUS = When(f"on {', '.join(SUCCESS_REWARD_TASKS)} where {100 * FAILED_SHARE:.0f} % or more of "
             f"the demonstrations miss their goal and they are not relabelled", "data", _bonus)
SLOW = When(f"where the demonstrations' typical motion command is {100 * SLOW_COMMAND:.0f} % of "
            f"the arm's largest or less", "data", _slow)
AFTER_BONUS = When("with the success bonus (chosen or given)", "data",
                   lambda i: {} if (i.options.get("success_reward") or 0) > 0 else None)


def run_length(i: Inputs) -> int | None:
    """The epochs a run will train (given, or chosen by a row), or None where an early stop
    decides it (dgail without --epochs or --preset)."""
    if i.options.get("epochs") is not None:
        return int(i.options["epochs"])
    if i.options.get("until_success"):
        return None
    from dgail.loop import LoopConfig
    return LoopConfig.epochs


def _long_on_cpu(i: Inputs) -> int | None:
    """The run's epochs where it is COMPILE_EPOCHS or more on the CPU, else None."""
    epochs = run_length(i)
    if epochs is None or epochs < COMPILE_EPOCHS or str(i.options.get("device", "cpu")) != "cpu":
        return None
    return epochs


def _long(i: Inputs):
    epochs = _long_on_cpu(i)
    if epochs is None:
        return None
    from dgail.fused import cpp_compiler
    compiler = cpp_compiler()
    return {"epochs": epochs, "compiler": compiler} if compiler else None


LONG_RUN = When(f"in runs of {COMPILE_EPOCHS} epochs or more on the CPU, where a C++ compiler is "
                f"found", "length", _long)


@dataclass(frozen=True)
class Computed:
    """A value computed where the row applies (from the inputs or the machine), and in words."""

    value: Callable[[Inputs], Any]
    text: str | Callable[[], str]

    def __str__(self) -> str:
        return self.text() if callable(self.text) else self.text


@dataclass(frozen=True)
class Default:
    """One row: for `methods`, `option` takes `value` where `when` holds and it is not given."""

    methods: tuple[str, ...]
    option: str
    value: Any
    when: When
    evidence: str
    """Where in docs/ the measurement behind it is (file#anchor)."""
    says: str | None
    """The line said where it applies, formatted with the condition's figures, `value` and
    `flag`; None: applied without a line (--explain lists it)."""
    with_preset: bool = False
    """Applies under a --preset too."""
    clashes: tuple[str, ...] = ()
    """Options it does not combine with: where one is given (true), the row is left out and
    that is said."""
    name: str | None = None
    """What it is, in words, for the line that says it was left out."""


DEFAULTS: tuple[Default, ...] = (
    Default(("dgail",), "until_success", DEFAULT_UNTIL_SUCCESS, WITHOUT_LENGTH,
            "docs/methods.md#methods-of-dgail-train---method-m",
            "stops early once the monitor's success EWMA is >= {value:g} for {patience} epochs "
            "in a row (--until-success 0: off)"),
    # the builtin expert's demonstrations: the line is builtin_demos' (dgail.resolve)
    Default(DEMO_METHODS, "num_demos",
            Computed(lambda i: METHOD_NUM_DEMOS.get(i.method, DEFAULT_NUM_DEMOS),
                     lambda: ", ".join(f"{n} ({m})" for m, n in METHOD_NUM_DEMOS.items())
                     + f", {DEFAULT_NUM_DEMOS} (the others)"),
            BUILTIN_DEMOS,
            "docs/results/dgail-defaults/README.md#20-the-main-job-1000-demonstrations", None,
            with_preset=True),
    Default(OFF_POLICY, "matmul_dtype",
            Computed(lambda i: _best_matmul_dtype(),
                     "bfloat16 on a CPU with AMX or AVX512-BF16 units, else float32"),
            MACHINE, "docs/results/bench/README.md#111-on-the-cpu-with-amx-bf16-units", None,
            with_preset=True),
    # dgail below FEW_DEMOS: the reward log D - log(1 - D) instead of D, translation-invariant
    # inputs, and D learning 10 times slower than the paper's 2e-3. Chosen on validation tasks
    # with 25 and 100 push demonstrations: D separates the few demonstrations from the
    # generator's pairs almost perfectly and the reward D is ~0 on everything the policy does,
    # while the log-odds still rank its pairs; at D's own rate D sharpens on the same 25 episodes
    # until its ranking no longer guides the policy (push 25 peaks near epoch 20 and declines),
    # at 2e-4 it keeps improving to 40 epochs. Quarter-turned demonstrations (as for bc) lifted
    # push 25 on the validation tasks from 72.5 % to 87.5 %.
    Default(("dgail",), "reward_form", "logit", FEW,
            "docs/results/exp4-few-demos/README.md"
            "#63-the-reward-from-d-with-few-demonstrations-d-or-its-log-odds",
            "{n_demos} demonstrations (fewer than {below}): {flag} {value}"),
    Default(("dgail",), "input_frame", "relative", FEW,
            "docs/methods.md#few-demonstrations---num-demos-the-input-frame-and-expert-relabelling",
            "{n_demos} demonstrations (fewer than {below}): {flag} {value}"),
    Default(("dgail",), "disc_lr", 2e-4, FEW,
            "docs/results/exp4-few-demos/README.md"
            "#64-a-slower-discriminator-with-few-demonstrations-ds-learning-rate-and-a-clipped-"
            "reward",
            "{n_demos} demonstrations (fewer than {below}): {flag} {value}"),
    # bc too: demonstrations turned by random quarter turns about the block's vertical axis
    # (dgail.symmetry). On validation tasks it doubled what bc learns from 10 and 25
    # demonstrations of either task and raised 100 push demonstrations from 55 % to 72 %
    # (docs/RESULTS.md section 6)
    Default(("dgail", "bc"), "demo_rotate", "c4", FEW,
            "docs/results/exp4-few-demos/README.md"
            "#66-demonstrations-turned-about-the-vertical-axis---demo-rotate-c4-the-default-"
            "below-1000",
            "{n_demos} demonstrations (fewer than {below}): {flag} {value}"),
    # dgail skips idle steps: on the keyboard-style demonstrator's 100 push episodes (20 epochs)
    # the monitor's mean over epochs 11-19 rose from 0.526 / 0.548 to 0.718 / 0.730 (seeds 0 / 1)
    # and the held-out success from 52.6 / 53.6 % (40 epochs) to 66.8 / 73.6 % (7.1).
    # Relabelling failures (`demo_failures`) is not a default: on the same demonstrations it left
    # the monitor where it was (0.522 alone against 0.526; 0.696 with the skip against 0.718).
    Default(("dgail",), "demo_idle", "skip", IDLE,
            "docs/results/exp5-demo-quality/README.md"
            "#71-idle-steps-skipped-failures-relabelled-with-the-goal-they-reached",
            "{idle:.0f} % of the demonstrations' steps are idle before their goal is reached: "
            "those are skipped (--demo-idle keep: all steps)"),
    # where FAILED_SHARE or more of the episodes miss their goal, dgail adds the success bonus
    # (dgail.success): on the same demonstrations (78 % successful, idle steps skipped) the
    # held-out success at 20 epochs rose from 66.8 / 73.6 % to 90.8 / 90.4 % and on the weaker
    # expert's (50 % successful) from 28.6 % (40 epochs) to 66.0 % (63.8 / 68.2 %; 7.5); files of
    # successful episodes (the expert's recordings) are trained as before; push only
    # (SUCCESS_REWARD_TASKS)
    Default(("dgail",), "success_reward", SUCCESS_BONUS, BONUS,
            "docs/results/exp5-demo-quality/README.md"
            "#75-past-the-demonstrator-a-success-bonus-learnt-from-the-file---success-reward",
            "{failed} of {n} demonstrations miss their goal at the last step: the reward adds "
            "{value:g} x a success classifier learnt from their recorded per-step success, so "
            "that the policy is paid for reaching the goal rather than for moving as they do "
            "(--success-reward 0: off)",
            clashes=("demo_relabel",), name="the success bonus"),
    Default(("dgail",), "epochs", SUCCESS_BONUS_EPOCHS, AFTER_BONUS,
            "docs/results/exp5-demo-quality/README.md"
            "#75-past-the-demonstrator-a-success-bonus-learnt-from-the-file---success-reward",
            "with the success bonus a run is on its plateau by epoch {value}: --epochs {value} "
            "(--epochs N: another length)"),
    Default(OFF_POLICY, "compile_updates", True, LONG_RUN,
            "docs/results/bench/README.md#116-the-learning-iteration-compiled---compile",
            "{epochs} epochs: each learning iteration compiled with {compiler} (the compilation, "
            "10 s to 2 min at the start, is repaid within a few epochs; --no-compile: eager)",
            with_preset=True, clashes=("grad_penalty",), name="the compiled iteration"),
)
"""The defaults `dgail train` chooses, in the order they are judged."""

RELABEL_FAILURES = Default(
    ("dgail",), "demo_failures", "relabel", FAILING,
    "docs/results/exp5-demo-quality/README.md"
    "#71-idle-steps-skipped-failures-relabelled-with-the-goal-they-reached",
    "{every} {n} demonstrations miss their goal at the last step: each is given the goal it "
    "reached (--demo-failures keep: as recorded)")
"""A row measured and not kept (see demo_idle's): failures relabelled where FAILED_SHARE of the
episodes or more miss their goal."""
FULL_SPEED = Default(
    ("dgail",), "demo_speed", "scale", SLOW,
    "docs/methods.md#faster-than-the-demonstrator---demo-speed-scalecontract-measured-not-to-help",
    "the demonstrations command {command:.0f} % of the arm's largest motion step: their motion "
    "is scaled by {factor:.2f} (--demo-speed keep: as recorded)")
"""A row measured and not kept (SLOW_COMMAND): slow demonstrations moved at the arm's speed."""


def _best_matmul_dtype() -> str:
    from dgail.offpolicy import best_matmul_dtype
    return best_matmul_dtype()


@dataclass(frozen=True)
class Choice:
    """What was chosen for a training (a row that applied, or a note on the inputs), and why."""

    reason: str
    """In words, with the inputs' figures (without the evidence)."""
    evidence: str | None = None
    option: str | None = None
    """The option set (None: a note, nothing set)."""
    value: Any = None
    said: bool = True
    """Said as the training starts (False: listed by --explain only)."""
    when: str | None = None
    """The row's condition, in words."""

    @property
    def line(self) -> str:
        return f"{self.reason} ({self.evidence})" if self.evidence else self.reason


def when_text(row: Default, method: str | None = None) -> str:
    """A row's condition in words (a few-demonstration row's with `method`'s numbers), and the
    options it does not combine with."""
    if row.clashes:
        return f"{_when_text(row, method)} (not with {' or '.join(map(flag_of, row.clashes))})"
    return _when_text(row, method)


def _when_text(row: Default, method: str | None) -> str:
    if row.when is not FEW:
        return row.when.text
    method = method or row.methods[0]
    tasks = [(task, n) for key, n in FEW_DEMOS.items() if isinstance(key, tuple)
             for m, task in [key] if m == method]
    own = FEW_DEMOS.get(method, 0)
    if not tasks:
        return f"with fewer than {own} demonstrations"
    on = ", ".join(f"{n} demonstrations on {task}" for task, n in tasks)
    return f"with fewer than {on}, {own} on the other tasks"


def rows(stage: str | None = None, method: str | None = None) -> Iterator[Default]:
    """The table's rows (of `stage`, for `method`), in its order."""
    for row in DEFAULTS:
        if (stage is None or row.when.stage == stage) and (method is None
                                                           or method in row.methods):
            yield row


def apply(stage: str, inputs: Inputs, say: Callable[[Choice], None] = lambda c: None,
          table: tuple[Default, ...] | None = None) -> None:
    """Apply the rows of `stage` for `inputs.method`: each that holds sets its option in
    `inputs.options` (and `inputs.chosen`) and is passed to `say` as a Choice; a row left out
    for an option it does not combine with is said too."""
    for row in DEFAULTS if table is None else table:
        if row.when.stage != stage or inputs.method not in row.methods:
            continue
        if inputs.preset is not None and not row.with_preset:
            continue
        if inputs.options.get(row.option) is not None:
            continue  # the user's value (or a row above) wins
        figures = row.when.test(inputs)
        if figures is None:
            continue
        value = row.value.value(inputs) if isinstance(row.value, Computed) else row.value
        when = when_text(row, inputs.method)
        reason = (row.says or f"{flag_of(row.option)} {value}: {when}").format(
            value=value, flag=flag_of(row.option), **figures)
        clash = [flag_of(o) for o in row.clashes if inputs.options.get(o)]
        if clash:
            say(Choice(f"{reason.split(': ')[0]}, but {' and '.join(clash)} do not combine with "
                       f"{row.name or flag_of(row.option)}: trained without it", row.evidence))
            continue
        inputs.options[row.option] = value
        inputs.chosen[row.option] = value
        say(Choice(reason, row.evidence, row.option, value, said=row.says is not None,
                   when=when))


def early_stop(method: str, preset: str | None, epochs: int | None,
               until_success: float | None) -> float | None:
    """LoopConfig.until_success of a new run: as given (0: off), else the table's (dgail
    without --epochs or --preset: DEFAULT_UNTIL_SUCCESS), else off."""
    if until_success is not None:
        return until_success or None
    inputs = Inputs(method, preset=preset, options={"epochs": epochs})
    apply("inputs", inputs, table=tuple(r for r in DEFAULTS if r.option == "until_success"))
    return inputs.chosen.get("until_success")


def few_demo_defaults(method: str, task: str, n_demos: int | None, preset: str | None = None
                      ) -> dict[str, Any]:
    """Option -> value that the table's few-demonstration rows give `method` trained on
    `n_demos` episodes of `task`."""
    inputs = Inputs(method, task, preset, n_demos=n_demos)
    apply("count", inputs)
    return dict(inputs.chosen)


def demo_quality_defaults(method: str, demos, preset: str | None = None,
                          options: dict[str, Any] | None = None) -> list[tuple[str, Any, str]]:
    """(option, value, why) that the table's data rows give `method` learning from `demos`
    (the episodes it will learn from), judged from the demonstrations themselves: their goals
    and achieved goals (the success metadata is not needed) and their actions."""
    inputs = Inputs(method, demos.task, preset, options, data=demos)
    out = []
    apply("data", inputs, lambda c: out.append((c.option, c.value, c.reason))
          if c.option is not None else None)
    return out


def failed_demos_note(demos, failures: str) -> str | None:
    """A line for a training that learns from `demos` as recorded (`failures` 'keep') although
    at least FAILED_SHARE of them miss their goal at the last step (judged from the goals, so a
    file without success metadata is judged the same way): what is done, and what else can be."""
    if failures != "keep":
        return None
    figures = _failing(Inputs("", demos.task, data=demos))
    if figures is None:
        return None
    return (f"{figures['every']} {figures['n']} demonstrations miss their goal at the last step "
            f"and are learnt from as recorded (--demo-failures relabel gives each the goal it "
            f"reached; `dgail demos filter --success-only` keeps the successes; docs/methods.md)")


def success_labels_note(inputs: Inputs) -> str | None:
    """A line where the success bonus would be dgail's default (BONUS's condition on the goals)
    but the file's per-step success labels (is_success) hold one class only, so that there is
    nothing to learn the classifier from: the bonus is not added, and the line says so and why
    (a file whose labels disagree with its goals is worth a look)."""
    i = inputs
    if (i.method != "dgail" or "success_reward" in i.given or i.data.task not in
            SUCCESS_REWARD_TASKS or i.options.get("demo_failures") == "relabel"
            or 0.0 < i.recorded_success < 1.0):
        return None
    figures = _failing(i)
    if figures is None:
        return None
    label = "a failure" if i.recorded_success == 0.0 else "a success"
    return (f"{figures['every']} {figures['n']} demonstrations miss their goal at the last step, "
            f"but every per-step success label (is_success) of the file is {label}: the "
            f"success bonus, the default there, needs both and is not added (docs/methods.md)")


def eager_note(inputs: Inputs) -> str | None:
    """A line where a run would be compiled by default (LONG_RUN) but no C++ compiler is found:
    it runs eager, and the line says so and how to have it compiled."""
    i = inputs
    if i.method not in OFF_POLICY or i.options.get("compile_updates") is not None:
        return None
    epochs = _long_on_cpu(i)
    if epochs is None:
        return None
    from dgail.fused import cpp_compiler
    if cpp_compiler():
        return None
    return (f"{epochs} epochs would run the learning iteration compiled, but torch.compile finds "
            f"no C++ compiler (g++ or clang++ on PATH, or $CXX): eager, each epoch slower "
            f"(install one for --compile)")


def value_text(row: Default) -> str:
    """A row's value in words."""
    value = row.value
    return str(value) if isinstance(value, Computed) else \
        f"{value:g}" if isinstance(value, float) else str(value)

