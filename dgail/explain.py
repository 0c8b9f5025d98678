"""What will be used, in words: each option's default as `dgail train --help` shows it (the
methods' configs and the rows of dgail.defaults' table), and a training's resolved config with
each choice and its reason (`dgail train --explain`)."""

from __future__ import annotations

from typing import Any

from dgail.configs import to_dict
from dgail.defaults import DEFAULTS, MACHINE, Computed, value_text, when_text
from dgail.methods import get_method
from dgail.options import METHOD_NAMES, OPTIONS, Option, config_options, flag_of
from dgail.presets import preset_settings
from dgail.resolve import TrainingPlan


def _get(config, path: str):
    for part in path.split("."):
        config = getattr(config, part)
    return config


def _words(option: Option, value: Any) -> str:
    if value is None:
        return option.unset
    if isinstance(value, bool) and option.flag and "/" in option.flag:
        on, off = option.flag.split("/")
        return on if value else off
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _methods(methods, of: tuple[str, ...]) -> str:
    """' (m1, m2)', or '' where `methods` are all of `of` and `of` is every method."""
    if tuple(methods) == of and of == METHOD_NAMES:
        return ""
    return f" ({', '.join(methods)})"


def method_defaults(option: Option) -> dict[str, Any]:
    """Method -> the value of `option`'s field in its `dgail train` config before the options
    and the table (dgail.methods' registry)."""
    return {m: _get(get_method(m).default_config(), option.field_of(m)) for m in option.methods}


def option_help(option: Option) -> str:
    """`option`'s help with the value that will be used: its methods' own (grouped by value)
    and, where the table has rows for it, each with its condition."""
    if not option.config or option.default is not None:
        return option.help  # a run argument, or a default of its own (the CLI shows it)
    rows = [r for r in DEFAULTS if r.option == option.name]
    always = {m for r in rows if r.when is MACHINE for m in r.methods}
    by_value: dict[str, list[str]] = {}
    for m, value in method_defaults(option).items():
        if m not in always:
            by_value.setdefault(_words(option, value), []).append(m)
    parts = [f"{v}{_methods(ms, option.methods)}" for v, ms in by_value.items()]
    for row in rows:
        texts: dict[str, list[str]] = {}
        for m in row.methods:
            if m in option.methods:
                texts.setdefault(when_text(row, m), []).append(m)
        for when, ms in texts.items():
            who = ", ".join(ms) if tuple(ms) != option.methods else ""
            value = value_text(row) if isinstance(row.value, Computed) else \
                _words(option, row.value)
            parts.append(f"{value}{_methods(ms, option.methods)}" if row.when is MACHINE
                         else f"{who} {when}: {value}".strip())
    return f"{option.help} Default: {'; '.join(parts)}."


def _leaves(doc: dict, prefix: str = ""):
    for key, value in doc.items():
        if isinstance(value, dict):
            yield from _leaves(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def explain(plan: TrainingPlan) -> list[str]:
    """`dgail train --explain`: the lines that say what the run would be, each default chosen
    for its inputs (with its reason and evidence) and its config, each field with where its
    value comes from."""
    config = plan.config
    lines = [f"dgail train --method {plan.method}: task {config.loop.task}, demonstrations "
             f"{plan.demos or 'none'}" + (f", resuming {plan.resume}" if plan.resume else "")]
    if plan.resume is not None:
        lines.append("the run's own config (options other than --epochs, --device and "
                     "--threads are not applied to a resumed run)")
    fields = config_options(plan.method)
    source: dict[str, str] = {}
    preset = config.loop.preset if plan.resume is None else None
    if preset is not None:
        source.update({path: f"--preset {preset}" for path in preset_settings(preset,
                                                                              plan.method)})
    chosen = [c for c in plan.chosen if c.option is not None]
    if plan.chosen:
        lines.append("chosen for these inputs (dgail/defaults.py; an option given wins):")
    n = 0
    for c in plan.chosen:
        if c.option is None:
            lines.append(f"  note: {c.line}")
            continue
        n += 1
        value = _words(next(o for o in OPTIONS if o.name == c.option), c.value)
        head = value if value.startswith("--") else f"{flag_of(c.option)} {value}"  # a switch
        reason = c.reason if c.said else f"{head}: {c.when} (not said as a training starts)"
        if not reason.startswith(head) and not reason.endswith(head):
            reason = f"{head}: {reason}"
        lines.append(f"  [{n}] {reason}" + (f" [{c.evidence}]" if c.evidence else ""))
        if c.option in fields:
            source[fields[c.option]] = f"[{n}]"
    for name in plan.given:
        if name in fields:
            source[fields[name]] = f"given {flag_of(name)}"
    if not chosen and plan.resume is None:
        lines.append("chosen for these inputs: nothing (dgail/defaults.py)")
    lines.append("config (the run's config.json, as it continues):" if plan.resume else
                 "config (as config.json will hold it; unmarked: the method's default):")
    doc = to_dict(config)
    width = max(len(path) for path, _ in _leaves(doc))
    for path, value in _leaves(doc):
        mark = source.get(path, "")
        lines.append(f"  {path:<{width}}  {value!r}" + (f"  <- {mark}" if mark else ""))
    return lines
