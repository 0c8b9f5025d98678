"""Each option of `dgail train` is declared once (dgail.options) and read from there by the CLI,
the Python API and the resolver; the defaults dgail chooses are one table (dgail.defaults), and
`dgail train --explain` shows the config a run would have and each choice, training nothing."""

import dataclasses
import inspect
import re

import pytest

from helpers import ROOT

from dgail.defaults import DEFAULTS, FULL_SPEED, RELABEL_FAILURES, STAGES
from dgail.methods import get_method
from dgail.options import (FIXED_FIELDS, METHOD_NAMES, OPTIONS, PANELS, config_options,
                           run_arguments)


def leaf_fields(config, prefix=""):
    """The dotted paths of a config's fields that hold values (not nested configs)."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            yield from leaf_fields(value, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}"


def declaration_problems(options, fixed) -> list[str]:
    """Every field of every method's `dgail train` config with no declaration or more than one
    (an option's field, or FIXED_FIELDS), and every declared field a method that takes the
    option lacks."""
    problems = []
    for method in METHOD_NAMES:
        config = get_method(method).default_config()
        paths = set(leaf_fields(config))
        for path in sorted(paths):
            declared = [o.name for o in options if path in o.all_fields()]
            declared += ["FIXED_FIELDS"] if path in fixed else []
            if len(declared) != 1:
                problems.append(f"{method}: {path} declared {len(declared)} times {declared}")
        for o in options:
            if o.config and method in o.methods and o.field_of(method) not in paths:
                problems.append(f"{method}: {o.name} sets {o.field_of(method)}, not a field")
    names = [o.name for o in options]
    problems += [f"{n} declared {names.count(n)} times" for n in set(names) if names.count(n) > 1]
    return problems


def test_every_config_field_has_exactly_one_declaration():
    assert declaration_problems(OPTIONS, FIXED_FIELDS) == []


def test_a_field_declared_twice_or_not_at_all_is_found():
    zeta2 = next(o for o in OPTIONS if o.name == "zeta2")
    twice = (*OPTIONS, dataclasses.replace(zeta2, name="zeta2_again"))
    assert any("zeta2 declared 2 times" in p for p in declaration_problems(twice, FIXED_FIELDS))
    none = tuple(o for o in OPTIONS if o.name != "her_k")
    assert any("her_k declared 0 times" in p for p in declaration_problems(none, FIXED_FIELDS))
    fixed = {k: v for k, v in FIXED_FIELDS.items() if k != "loop.ddpg.gamma"}
    assert any("loop.ddpg.gamma declared 0" in p for p in declaration_problems(OPTIONS, fixed))
    wrong = (*OPTIONS[:-1], dataclasses.replace(OPTIONS[-1], methods=METHOD_NAMES))
    assert any("sets action_loss_mean, not a field" in p
               for p in declaration_problems(wrong, FIXED_FIELDS))


def test_declared_types_are_the_fields_types():
    for o in OPTIONS:
        for method in o.methods if o.config else ():
            value = get_method(method).default_config()
            for part in o.field_of(method).split("."):
                value = getattr(value, part)
            if value is not None:
                assert isinstance(value, o.type) or (o.type is float and isinstance(value, int)), \
                    (method, o.name, value)


def test_the_cli_the_api_and_the_resolver_read_the_declarations():
    import typer.main

    import dgail
    from dgail_cli.app import app
    from dgail_cli.train_cmds import TRAIN_PANELS

    params = {p.name: p for p in typer.main.get_command(app).commands["train"].params}
    assert set(params) == {o.name for o in OPTIONS}
    for o in OPTIONS:
        assert params[o.name].opts[0] == o.cli_flag
        assert getattr(params[o.name], "rich_help_panel", None) == o.panel
        assert params[o.name].help.startswith(o.help)
    assert list(TRAIN_PANELS) == list(PANELS)
    api = inspect.signature(dgail.train).parameters
    assert {o.name for o in OPTIONS if o.config} <= set(api)
    assert set(run_arguments()) - set(api) == {"explain"}
    from dgail.methods import get_method as method_of
    for method in METHOD_NAMES:  # the registry's options are the declarations'
        assert method_of(method).options == config_options(method)


def test_an_option_a_method_does_not_take_is_refused_by_its_flag():
    from dgail.errors import DgailError
    from dgail.methods import build_config

    with pytest.raises(DgailError, match=r"--compile does not apply to --method sgail"):
        build_config("sgail", "push", {"compile_updates": True})


def test_the_help_shows_each_methods_value_from_its_config():
    from dgail.explain import option_help
    from dgail.options import get_option

    assert "Default: 0.1 (dgail, ddpg-gail); 0.2 (ddpg-her, ddpgfd)." in \
        option_help(get_option("noise"))
    assert "Default: 10." in option_help(get_option("norm_clip"))
    matmul = option_help(get_option("matmul_dtype"))
    assert "Default: bfloat16 on a CPU with AMX" in matmul  # the config's float32 is never used


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_the_table_names_declared_options_and_links_into_docs():
    from dgail.options import get_option

    for row in (*DEFAULTS, RELABEL_FAILURES, FULL_SPEED):
        option = get_option(row.option)
        assert set(row.methods) <= set(option.methods), (row.option, row.methods)
        assert row.when.stage in STAGES
        path, _, anchor = row.evidence.partition("#")
        doc = ROOT / path
        assert doc.is_file(), row.evidence
        headings = {slug(line.lstrip("#")) for line in doc.read_text().splitlines()
                    if line.startswith("#")}
        assert anchor in headings, row.evidence


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_explain_prints_the_config_and_the_choices_and_trains_nothing(method, demo_file,
                                                                      tmp_path, cli):
    from dgail.configs import to_dict
    from dgail.resolve import resolve_training

    demos = [] if method == "ddpg-her" else ["--demos", demo_file]
    run = tmp_path / "run"
    result = cli("train", "--method", method, *demos, "--explain", "--run-dir", run,
                 "--workers", "0")
    assert result.exit_code == 0, result.output
    assert not run.exists()  # nothing trained, no run directory
    out = result.output
    assert out.startswith(f"dgail train --method {method}: task push")
    plan = resolve_training(method, None if method == "ddpg-her" else demo_file, seed=0,
                            workers=0)
    assert "loop.workers" in out and "<- given --workers" in out
    for path, value in (("loop.n_envs", plan.config.loop.n_envs),
                        ("loop.epochs", plan.config.loop.epochs),
                        ("loop.ddpg.input_frame", plan.config.loop.ddpg.input_frame)):
        assert re.search(rf"^  {re.escape(path)} +{re.escape(repr(value))}", out, re.M), path
    assert len([line for line in out.splitlines() if line.startswith("  loop.")]) == \
        len([k for k in _flat(to_dict(plan.config)) if k.startswith("loop.")])
    for choice in plan.chosen:  # each choice, with its evidence
        if choice.option is not None:
            assert choice.evidence in " ".join(out.split()), choice
    if method in ("dgail", "bc"):  # 6 demonstrations: the few-demonstration rows
        assert "--demo-rotate c4" in out and "<- [" in out


def _flat(doc, prefix=""):
    for k, v in doc.items():
        if isinstance(v, dict):
            yield from _flat(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}"


def test_explain_says_why_each_data_default_is_chosen(tmp_path, cli):
    from dgail.recording.experts import RecordConfig, record_demos

    keyboard = record_demos(RecordConfig("push", 12, expert="keyboard", n_envs=12, workers=0),
                            tmp_path / "keyboard.h5")
    result = cli("train", "--demos", keyboard, "--explain")
    assert result.exit_code == 0, result.output
    out = " ".join(result.output.split())
    assert "--demo-idle skip:" in out and "idle before their goal" in out
    assert "--success-reward 20:" in out and "exp5-demo-quality/README.md#75" in out
    assert "--epochs 20:" in out and "loop.epochs 20 <- [" in out
    assert "--matmul-dtype" in out and "chosen for the CPU" in out
    assert "note:" in out  # the failures learnt from as recorded
    given = cli("train", "--demos", keyboard, "--explain", "--success-reward", "0")
    assert "--success-reward 20" not in given.output
    assert re.search(r"^  success_reward +0\.0  <- given --success-reward$", given.output, re.M)
    # the bonus's 20 epochs compile the iteration; so does the bonus when it is given
    assert "--compile: 20 epochs:" in out and "loop.ddpg.compile_updates True <- [" in out
    given = " ".join(cli("train", "--demos", keyboard, "--explain", "--success-reward", "10")
                     .output.split())
    assert "--epochs 20:" in given and "loop.ddpg.compile_updates True <- [" in given


def test_long_runs_compile_where_a_compiler_is_found_and_say_so_where_not(demo_file, cli,
                                                                          monkeypatch):
    import dgail.fused

    def compiled(*args):
        out = " ".join(cli("train", "--demos", demo_file, "--explain", *args).output.split())
        return re.search(r"loop\.ddpg\.compile_updates (True|False)", out).group(1), out

    assert compiled("--epochs", "20")[0] == "True"
    assert compiled("--epochs", "19")[0] == "False"
    assert compiled("--preset", "paper-plus")[0] == "True"  # a preset's 50 epochs
    assert compiled()[0] == "True"  # the success bonus's 20 epochs (the file has failures)
    assert compiled("--success-reward", "0")[0] == "False"  # the early stop decides the length
    value, out = compiled("--epochs", "30", "--no-compile")
    assert value == "False" and "<- given --compile" in out
    value, out = compiled("--epochs", "30", "--grad-penalty", "1")
    assert value == "False" and "do not combine with the compiled iteration" in out
    monkeypatch.setattr(dgail.fused, "cpp_compiler", lambda: None)
    value, out = compiled("--epochs", "30")
    assert value == "False" and "finds no C++ compiler" in out and "eager" in out


def test_explain_of_a_preset_marks_its_fields(demo_file, cli):
    result = cli("train", "--demos", demo_file, "--preset", "paper-plus", "--explain",
                 "--epochs", "1")
    assert result.exit_code == 0, result.output
    assert re.search(r"^  loop\.ddpg\.input_frame +'relative'  <- --preset paper-plus$",
                     result.output, re.M)
    assert re.search(r"^  loop\.epochs +1  <- given --epochs$", result.output, re.M)
