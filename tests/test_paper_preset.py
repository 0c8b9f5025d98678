"""`--preset paper`: the paper's settings (section 4.2, Algorithm 1, eq. 16) and the HER baselines'
schedule with k workers, read back from a real run's config.json and counted in a real epoch."""

import json

import pytest

import dgail.presets as presets_mod
from dgail.offpolicy import DDPG
from dgail.sweep import Job, job_argv, make_grid
from dgail.methods import build_config
from dgail.options import METHOD_NAMES
from dgail.presets import PAPER_WORKERS, paper_settings

K = PAPER_WORKERS


@pytest.fixture
def small_paper_preset(monkeypatch):
    """The paper preset with 16-unit networks: the schedule is the preset's, the arithmetic small."""
    def small(method):
        settings = {**paper_settings(method), "loop.ddpg.hidden": (16,)}
        if "disc.lr" in settings:
            settings["disc.hidden"] = (16,)
        return settings

    monkeypatch.setitem(presets_mod.PRESETS, "paper", small)


@pytest.fixture
def counted(monkeypatch):
    """Counts of DDPG updates (critic steps, with their batch size) and soft target updates."""
    counts = {"updates": 0, "rows": [], "soft": 0}
    step, soft = DDPG.critic_step, DDPG.soft_update

    def counting_step(self, batch, *args, **kwargs):
        counts["updates"] += 1
        counts["rows"].append(len(batch["x"]))
        return step(self, batch, *args, **kwargs)

    def counting_soft(self):
        counts["soft"] += 1
        return soft(self)

    monkeypatch.setattr(DDPG, "critic_step", counting_step)
    monkeypatch.setattr(DDPG, "soft_update", counting_soft)
    return counts


@pytest.mark.slow
def test_one_paper_epoch_of_dgail_is_the_papers_settings_and_k_workers_schedule(
        tmp_path, demo_file, cli, small_paper_preset, counted):
    run = tmp_path / "run"
    result = cli("train", "--method", "dgail", "--preset", "paper", "--demos", demo_file,
                 "--num-demos", "6", "--zeta3", "0.5", "--epochs", "1", "--test-episodes", "2",
                 "--workers", "0", "--run-dir", run)
    assert result.exit_code == 0, result.output
    config = json.loads((run / "config.json").read_text())
    # the paper's section 4.2 and eq. (16), as published
    ddpg = config["loop"]["ddpg"]
    assert (ddpg["lr_actor"], ddpg["lr_critic"], config["disc"]["lr"]) == (1e-3, 1e-3, 2e-3)
    assert ddpg["adam_betas"] == [0.9, 0.99] and ddpg["gamma"] == 0.98
    assert (config["zeta1"], config["zeta2"]) == (1.0, 20.0)
    assert config["zeta3"] == 0.5  # given beside the preset: the option wins
    assert config["num_demos"] == 6
    assert config["actor_on_demos"] is False and config["action_loss_mean"] == "policy"
    assert config["bc_weight"] == 0 and config["pretrain_steps"] == 0
    assert config["demo_ratio"] == 1.0 and config["disc"]["reward_form"] == "d"
    assert config["loop"]["preset"] == "paper"
    # the HER baselines' schedule with k workers
    assert config["loop"]["ddpg"]["polyak"] == 0.95 and config["loop"]["ddpg"]["norm_clip"] == 5
    metrics = (run / "metrics.csv").read_text().splitlines()
    episodes = int(dict(zip(metrics[0].split(","), metrics[1].split(",")))["episodes"])
    assert episodes == K * 100
    assert counted["updates"] == 50 * 40 == 2000
    assert set(counted["rows"]) == {2 * K * 256}  # k x 256 exploration + as many demo pairs
    assert counted["soft"] == 50


@pytest.mark.slow
def test_one_paper_epoch_of_ddpg_her_is_the_baselines_schedule(tmp_path, cli,
                                                               small_paper_preset, counted):
    run = tmp_path / "run"
    result = cli("train", "--method", "ddpg-her", "--preset", "paper", "--env", "push",
                 "--epochs", "1", "--test-episodes", "2", "--workers", "0", "--run-dir", run)
    assert result.exit_code == 0, result.output
    config = json.loads((run / "config.json").read_text())
    assert (config["noise_eps"], config["random_eps"], config["her_k"]) == (0.2, 0.3, 4)
    assert config["loop"]["buffer_episodes"] * 50 == 10 ** 6
    metrics = (run / "metrics.csv").read_text().splitlines()
    assert int(dict(zip(metrics[0].split(","), metrics[1].split(",")))["episodes"]) == K * 100
    assert counted["updates"] == 2000 and set(counted["rows"]) == {K * 256}
    assert counted["soft"] == 50
    from dgail.report import find_runs  # the report says which preset a curve used

    assert find_runs([run])[0].setting == f"ddpg-her paper k={K:g}"


def test_every_method_has_the_preset_and_the_same_episodes_per_epoch():
    for method in METHOD_NAMES:
        config = build_config(method, "push", {}, demos="demos.h5", preset="paper")
        assert config.loop.preset == "paper"
        if method == "sgail":
            per_epoch = config.loop.n_envs * config.n_steps // 50 * config.loop.cycles_per_epoch
        elif method == "bc":  # no env interaction, but the off-policy methods' actor steps
            assert config.updates_per_cycle * config.loop.cycles_per_epoch == 2000
            assert config.batch_size == K * 256
            continue
        else:
            per_epoch = config.loop.n_envs * config.loop.cycles_per_epoch * getattr(
                config, "rollouts_per_cycle", 1)
        assert per_epoch == K * 100, method
    gail = build_config("ddpg-gail", "push", {}, demos="demos.h5", preset="paper")
    assert (gail.zeta2, gail.zeta3) == (0.0, 0.0)  # DDPG-GAIL stays itself under the preset


def test_k_may_be_a_multiple_of_one_half():
    from dgail.errors import DgailError

    settings = paper_settings("ddpg-her", 1.5)
    assert (settings["loop.n_envs"], settings["batch_size"]) == (3, 384)  # 150 episodes/epoch
    assert paper_settings("sgail", 1.5)["loop.n_envs"] * 500 // 50 == 150
    with pytest.raises(DgailError, match="multiple of 0.5"):
        paper_settings("dgail", 0.7)


def test_an_unknown_preset_is_refused(cli, demo_file):
    result = cli("train", "--preset", "nope", "--demos", demo_file)
    assert result.exit_code == 2 and "unknown preset 'nope'" in result.output
    assert "paper" in result.output


def test_sweep_passes_the_preset_to_every_job_and_keeps_the_grids_first_spelling(tmp_path, cli):
    jobs = make_grid(["ddpg-her"], ["push"], [0, 1], preset="paper")
    assert [j.name for j in jobs] == ["ddpg-her/push/paper-s0", "ddpg-her/push/paper-s1"]
    argv = job_argv(jobs[0], tmp_path, 3, {})
    assert argv[argv.index("--preset") + 1] == "paper"
    assert "--preset" not in job_argv(Job("ddpg-her", "push", 0), tmp_path, 3, {})
    for spelling in ("--grid", "--preset"):  # a grid's name after --preset still selects it
        result = cli("sweep", spelling, "seeds", "--dry-run", "--out", tmp_path)
        assert result.exit_code == 0, result.output
        assert "12 jobs" in result.output and "ddpg-gail/push/default-s3" in result.output
    result = cli("sweep", "--grid", "seeds", "--preset", "paper", "--dry-run", "--out", tmp_path)
    assert result.exit_code == 0 and "dgail/push/paper-s3" in result.output
    result = cli("sweep", "--preset", "nope", "--dry-run")
    assert result.exit_code == 2 and "--grid" in result.output


def _flat(config, prefix=""):
    from dgail.configs import to_dict

    out = {}
    for key, value in (to_dict(config) if not isinstance(config, dict) else config).items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_paper_plus_is_the_paper_preset_with_dgails_four_departures_only():
    from dgail.presets import PAPER_PLUS

    paper = _flat(build_config("dgail", "push", {}, demos="d.h5", preset="paper"))
    plus = _flat(build_config("dgail", "push", {}, demos="d.h5", preset="paper-plus"))
    changed = {k for k in paper if paper[k] != plus[k]}
    # the critic's target range follows from the reward's (log-odds: unbounded above)
    assert changed == set(PAPER_PLUS) | {"loop.preset", "loop.ddpg.target_clip"}
    assert (plus["loop.ddpg.input_frame"], plus["num_demos"], plus["disc.reward_form"],
            plus["noise_eps"]) == ("relative", 10_000, "logit", 0.1)
    assert plus["loop.preset"] == "paper-plus"
    # an option given beside it still wins
    given = build_config("dgail", "push", {"noise": 0.2}, demos="d.h5", preset="paper-plus")
    assert given.noise_eps == 0.2 and given.disc.reward_form == "logit"
    for method in METHOD_NAMES:  # the baselines keep the paper preset
        if method == "dgail":
            continue
        a = _flat(build_config(method, "push", {}, demos="d.h5", preset="paper"))
        b = _flat(build_config(method, "push", {}, demos="d.h5", preset="paper-plus"))
        assert {k for k in a if a[k] != b[k]} == {"loop.preset"}, method


@pytest.mark.slow
def test_a_paper_plus_run_records_its_preset_and_the_report_names_it(
        tmp_path, demo_file, cli, monkeypatch):
    def small(method):
        return {**presets_mod.paper_plus_settings(method), "loop.ddpg.hidden": (16,),
                "disc.hidden": (16,), "loop.cycles_per_epoch": 2}

    monkeypatch.setitem(presets_mod.PRESETS, "paper-plus", small)
    run = tmp_path / "run"
    result = cli("train", "--method", "dgail", "--preset", "paper-plus", "--demos", demo_file,
                 "--num-demos", "6", "--epochs", "1", "--test-episodes", "2", "--workers", "0",
                 "--run-dir", run)
    assert result.exit_code == 0, result.output
    config = json.loads((run / "config.json").read_text())
    assert config["loop"]["preset"] == "paper-plus" and config["noise_eps"] == 0.1
    assert config["loop"]["ddpg"]["input_frame"] == "relative"
    assert config["disc"]["reward_form"] == "logit" and config["num_demos"] == 6
    from dgail.report import find_runs

    per_epoch = 2 * K * 2  # 2k episodes per cycle, two cycles
    assert find_runs([run])[0].label == f"dgail relative log-odds paper-plus k={per_epoch / 100:g}"
