"""The Python API: `dgail.record`, `dgail.train`, `dgail.evaluate` do what the CLI does, and the
same inputs give the same config.json through either."""

import json
import sys

import dgail

TINY = dict(cycles=1, n_envs=2, updates=2, batch_size=16, test_episodes=2, buffer_episodes=20,
            workers=0, pretrain_steps=10, epochs=1)


def flags(options: dict) -> list[str]:
    return [x for k, v in options.items() for x in (f"--{k.replace('_', '-')}", str(v))]


def config_of(run) -> dict:
    config = json.loads((run / "config.json").read_text())
    config.pop("command")
    return config


def test_import_dgail_is_light():
    import subprocess

    code = "import dgail, sys; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_api_and_cli_write_the_same_config(tmp_path, cli):
    demos = dgail.record("push", n=4, out=tmp_path / "demos.h5", n_envs=4, workers=0)
    assert demos.exists()
    said = []
    result = dgail.train(demos=demos, run_dir=tmp_path / "api", num_demos=3, say=said.append,
                         **TINY)
    assert result.run_dir == tmp_path / "api" and len(result.metrics) == 1
    # 3 demonstrations: the few-demonstration defaults, chosen and said
    assert any("--demo-rotate c4" in line for line in result.choices) and said == result.choices
    out = cli("train", "--demos", demos, "--run-dir", tmp_path / "cli", "--num-demos", 3,
              *flags(TINY))
    assert out.exit_code == 0, out.output
    for line in result.choices:
        assert line.split(" (docs")[0] in " ".join(out.output.split())
    assert config_of(tmp_path / "api") == config_of(tmp_path / "cli")
    stats = dgail.evaluate(result.run_dir, episodes=2, checkpoint="last", workers=0)
    assert stats["episodes"] == 2 and 0.0 <= stats["success_rate"] <= 1.0


def test_a_training_reads_its_demonstrations_once_and_learns_the_same(tmp_path, monkeypatch):
    import dgail.data
    from dgail.methods import train as train_method
    from dgail.resolve import resolve_training

    demos = dgail.record("push", n=4, out=tmp_path / "demos.h5", n_envs=4, workers=0)
    read, real = [], dgail.data.load_demos

    def counted(*args, **kwargs):
        if kwargs.get("max_episodes") != 1:  # 1: the header read that finds the task
            read.append(kwargs.get("max_episodes"))
        return real(*args, **kwargs)

    monkeypatch.setattr(dgail.data, "load_demos", counted)
    once = dgail.train(demos=demos, run_dir=tmp_path / "once", num_demos=3, say=None, **TINY)
    assert read == [3]  # the quality checks' read, handed on to the trainer
    plan = resolve_training("dgail", demos, seed=0, num_demos=3, **TINY)
    read.clear()
    _, rows = train_method(plan.method, plan.config, plan.demos, run_dir=tmp_path / "twice")
    assert read == [3]  # without the plan's episodes the trainer reads them itself
    drop = ("time/wall_s",)
    assert [{k: v for k, v in r.items() if k not in drop} for r in once.metrics] == \
           [{k: v for k, v in r.items() if k not in drop} for r in rows]
