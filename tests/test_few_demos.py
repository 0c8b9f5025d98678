"""Learning from few demonstrations: behaviour cloning as a method, expert relabelling of the
demonstrations' goals, and --num-demos."""

import numpy as np
import pytest
import torch

from dgail.checkpoints import read_checkpoint
from dgail.configs import to_dict
from dgail.data import read_demos
from dgail.envs import VecEnv
from dgail.runs import RunDir
from dgail.methods import build_config

from helpers import TINY, TINY_FLAGS, metrics_rows

BC_FLAGS = ["--method", "bc", *TINY_FLAGS, "--updates", "5", "--batch-size", "32"]


def test_bc_resumes_bit_identically(tmp_path, demo_file, cli):
    """Two epochs in one go, and one epoch + --resume for the second, give the same weights and
    the same metrics (but for the wall clock)."""
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    args = [*BC_FLAGS, "--demos", demo_file, "--demo-relabel", "0.5"]
    assert cli("train", *args, "--epochs", "2", "--run-dir", straight).exit_code == 0
    assert cli("train", *args, "--epochs", "1", "--run-dir", resumed).exit_code == 0
    assert cli("train", "--resume", resumed, "--epochs", "2").exit_code == 0
    a, _ = read_checkpoint(straight / "checkpoints" / "last.safetensors")
    b, _ = read_checkpoint(resumed / "checkpoints" / "last.safetensors")
    assert a.keys() == b.keys() and any(k.startswith("module/actor/") for k in a)
    assert all(torch.equal(a[k], b[k]) for k in a)
    drop = ("time/wall_s",)
    assert [{k: v for k, v in r.items() if k not in drop} for r in metrics_rows(straight)] == \
           [{k: v for k, v in r.items() if k not in drop} for r in metrics_rows(resumed)]
    config = RunDir.open(straight).config()
    assert config["method"] == "bc" and config["demo_relabel"] == 0.5
    assert config["loop"]["ddpg"]["input_frame"] == "relative"  # bc's default
    # its weights moved towards the demonstrated actions
    rows = metrics_rows(straight)
    assert float(rows[1]["train/loss/bc"]) < float(rows[0]["train/loss/bc"])


def test_bc_fits_the_demonstrated_actions(tmp_path, demo_file):
    from dgail.algos.bc import BC

    config = build_config("bc", "push", {**TINY, "epochs": 1, "updates": 100, "batch_size": 64},
                          demos="x")
    demos = read_demos(demo_file)
    trainer = BC(config, RunDir.create(tmp_path / "r", to_dict(config)), demos)
    obs, goal = demos.observations[:, :-1].reshape(-1, 25), demos.desired_goals[:, :-1].reshape(-1, 3)
    actions = demos.actions.reshape(-1, 4)
    before = np.mean((trainer.agent.act(obs, goal) - actions) ** 2)
    for _ in range(5):
        trainer.cycle()
    after = np.mean((trainer.agent.act(obs, goal) - actions) ** 2)
    assert after < 0.2 * before


def _spy(buffer, seen):
    """Record every batch a trainer gathers from `buffer` (a cycle gathers all its batches in
    one call)."""
    real = buffer.gather

    def sample(*args, **kwargs):
        out = real(*args, **kwargs)
        seen.append(out)
        return out

    buffer.gather = sample


def _check_relabelled(samples, episodes, share):
    """Relabelled goals are achieved goals at a later step of the sampled row's own episode."""
    relabelled = np.concatenate([s["relabelled"] for s in samples])
    assert abs(relabelled.mean() - share) < 0.1
    ag = episodes["achieved_goal"]
    for s in samples:
        for i in np.flatnonzero(s["relabelled"]):
            ep, t = s["episode_index"][i], s["t"][i]
            match = np.flatnonzero(np.abs(ag[ep] - s["goal"][i]).max(1) < 1e-7)
            assert (match > t).any(), "not an achieved goal later in the same episode"
            others = np.delete(ag, ep, axis=0).reshape(-1, 3)
            # the scripted demos start from different block positions: no other episode has it
            assert not (np.abs(others - s["goal"][i]).max(1) < 1e-7).any()
        kept = ~s["relabelled"]
        np.testing.assert_array_equal(s["goal"][kept],
                                      episodes["desired_goal"][s["episode_index"][kept],
                                                               s["t"][kept]])


def test_bc_relabels_demonstration_goals_within_their_own_episode(tmp_path, demo_file):
    from dgail.algos.bc import BC

    config = build_config("bc", "push", {**TINY, "updates": 4, "batch_size": 128,
                                         "demo_relabel": 0.5}, demos="x")
    trainer = BC(config, RunDir.create(tmp_path / "r", to_dict(config)), read_demos(demo_file))
    seen = []
    _spy(trainer.demo_buffer, seen)
    trainer.cycle()
    assert [len(s["obs"]) for s in seen] == [4 * 128]
    _check_relabelled(seen, trainer.demo_buffer.data, 0.5)


@pytest.mark.parametrize("gen_relabel", [0.0, 1.0])
def test_dgail_relabels_demo_pairs_and_optionally_its_own(tmp_path, demo_file, gen_relabel):
    from dgail.algos.dgail import DGAIL

    config = build_config("dgail", "push", {**TINY, "updates": 3, "batch_size": 128,
                                            "pretrain_steps": 0, "demo_relabel": 0.8,
                                            "gen_relabel": gen_relabel}, demos="x")
    trainer = DGAIL(config, RunDir.create(tmp_path / "r", to_dict(config)),
                    read_demos(demo_file))
    demo_seen, gen_seen = [], []
    _spy(trainer.demo_buffer, demo_seen)
    _spy(trainer.replay, gen_seen)
    with VecEnv("push", 2, workers=0) as trainer.venv:
        trainer.cycle()
    assert [len(s["obs"]) for s in demo_seen + gen_seen] == [3 * 128, 3 * 128]
    _check_relabelled(demo_seen, trainer.demo_buffer.data, 0.8)
    gen_relabelled = np.concatenate([s["relabelled"] for s in gen_seen])
    assert gen_relabelled.mean() == gen_relabel


def test_ddpgfd_demo_relabel_overrides_her_on_the_demonstrations(tmp_path, demo_file):
    from dgail.algos.ddpgfd import DDPGfD

    config = build_config("ddpgfd", "push", {**TINY, "batch_size": 400, "demo_relabel": 0.0},
                          demos="x")
    trainer = DDPGfD(config, RunDir.create(tmp_path / "r", to_dict(config)),
                     read_demos(demo_file))
    with VecEnv("push", 2, workers=0) as trainer.venv:
        trainer.collect(0.2, 0.3)
    seen = []
    _spy(trainer.demo_buffer, seen)
    batch = trainer.sample_batch()
    assert not seen[0]["relabelled"].any()
    assert batch["is_demo"].sum() == 400


@pytest.mark.parametrize("method", ["bc", "dgail", "ddpgfd", "ddpg-gail", "sgail"])
def test_num_demos_beyond_the_file_is_exit_2_naming_file_and_count(method, tmp_path, demo_file,
                                                                   cli):
    run = tmp_path / "run"
    result = cli("train", "--method", method, "--demos", demo_file, "--num-demos", "7",
                 "--epochs", "1", "--workers", "0", "--run-dir", run)
    assert result.exit_code == 2
    assert str(demo_file) in result.output.replace("\n", "") and "holds only 6" in result.output
    assert not (run / "metrics.csv").exists()


def test_num_demos_takes_the_first_episodes_and_is_recorded(tmp_path, demo_file, cli):
    from dgail.algos.bc import BC

    config = build_config("bc", "push", {**TINY, "num_demos": 2}, demos="x")
    demos = read_demos(demo_file)
    trainer = BC(config, RunDir.create(tmp_path / "r", to_dict(config)), demos)
    np.testing.assert_array_equal(trainer.demo_buffer.data["action"], demos.actions[:2])
    run = tmp_path / "cli"
    assert cli("train", *BC_FLAGS, "--demos", demo_file, "--num-demos", "3", "--epochs", "1",
               "--run-dir", run).exit_code == 0
    assert RunDir.open(run).config()["num_demos"] == 3


@pytest.mark.parametrize("value", ["-0.1", "1.5"])
def test_relabel_probability_outside_0_1_is_exit_2(value, demo_file, cli):
    result = cli("train", *BC_FLAGS, "--demos", demo_file, "--demo-relabel", value)
    assert result.exit_code == 2 and "demo_relabel must be a probability" in result.output


def test_demos_sweep_trains_evaluates_and_reports_success_against_the_number_of_demos(
        tmp_path, demo_file, cli):
    """Experiment IV in small: one sweep trains bc on 2 and 4 demos and evaluates each last
    checkpoint on held-out tasks; the report plots and tabulates success against N."""
    import json

    from dgail.sweep import make_grid

    jobs = make_grid(["bc", "ddpg-her"], ["push"], [0], None, [2, 4])
    assert sorted(j.name for j in jobs) == ["bc/push/n2-s0", "bc/push/n4-s0",
                                            "ddpg-her/push/default-s0"]
    root = tmp_path / "sweep"
    args = ["sweep", "--methods", "bc", "--num-demos", "2,4", "--heldout", "3", "--epochs", "1",
            "--demos", demo_file, "--out", root, "--parallel", "1", "--",
            *BC_FLAGS[2:]]  # every job's `dgail train` options (without --method)
    result = cli(*args)
    assert result.exit_code == 0, result.output
    for n in (2, 4):
        run = root / "bc" / "push" / f"n{n}-s0"
        assert RunDir.open(run).config()["num_demos"] == n
        saved = json.loads((run / "eval" / "heldout-last-n3-s0.json").read_text())
        assert saved["episodes"] == 3 and saved["policy"].endswith("last.safetensors")
    assert cli(*args).output.count("skipped") == 2  # trained and evaluated: nothing to do
    other = root / "bc-absolute" / "n2"  # another input frame is another line, not more seeds
    assert cli("train", *BC_FLAGS, "--demos", demo_file, "--num-demos", "2", "--epochs", "1",
               "--input-frame", "absolute", "--run-dir", other).exit_code == 0
    assert cli("eval", other, "--checkpoint", "last", "--episodes", "3",
               "--workers", "0").exit_code == 0
    result = cli("report", root, "--out", tmp_path / "report")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "report" / "fig_demos_push.png").read_bytes()[:4] == b"\x89PNG"
    table = (tmp_path / "report" / "demos.md").read_text().splitlines()
    # bc's defaults below 1000 demonstrations: relative inputs, quarter-turned demonstrations
    rows = [r for r in table if r.startswith("| push | bc relative turned-c4 |")]
    assert [r.split("|")[3].strip() for r in rows] == ["2", "4"]
    assert [r.split("|")[3:5] for r in table if r.startswith("| push | bc turned-c4 |")] == [
        [" 2 ", " 1 "]]


def test_a_relative_frame_run_is_evaluated_in_the_frame_it_learnt(tmp_path, demo_file, cli):
    """The checkpoint records the input frame; the evaluated policy (in-process and in env
    workers) acts exactly as the trained agent."""
    from dgail.algos.bc import BC
    from dgail.checkpoints import PolicyCheckpoint

    run = tmp_path / "rel"
    assert cli("train", *BC_FLAGS, "--demos", demo_file, "--input-frame", "relative",
               "--epochs", "1", "--run-dir", run).exit_code == 0
    last = run / "checkpoints" / "last.safetensors"
    assert read_checkpoint(last)[1]["input_frame"] == "relative"
    policy = PolicyCheckpoint(last)
    config = build_config("bc", "push", {**TINY, "input_frame": "relative"}, demos="x")
    trainer = BC(config, RunDir.open(run), read_demos(demo_file))
    trainer.resume()
    demos = read_demos(demo_file)
    obs, goal = demos.observations[:, 7], demos.desired_goals[:, 7]
    np.testing.assert_allclose(policy(obs, goal), trainer.agent.act(obs, goal), atol=1e-6)
    np.testing.assert_allclose(policy.numpy_policy()(obs, goal), trainer.agent.act(obs, goal),
                               atol=1e-5)
    result = cli("train", *BC_FLAGS, "--demos", demo_file, "--input-frame", "polar")
    assert result.exit_code == 2 and "input_frame must be one of" in result.output


def test_few_builtin_demos_are_the_first_episodes_of_the_default_recording(tmp_path, monkeypatch,
                                                                          cli):
    """`dgail train --num-demos N` without --demos records only N episodes of the builtin expert
    (when the default file is not cached yet), and they are the first N of any longer
    recording: the expert is deterministic and episode i's task depends on i alone."""
    from dgail.recording.experts import RecordConfig, record_demos

    monkeypatch.setenv("DGAIL_CACHE", str(tmp_path / "cache"))
    longer = record_demos(RecordConfig(task="push", n=5, n_envs=5, workers=0), tmp_path / "n5.h5")
    run = tmp_path / "run"
    result = cli("train", *BC_FLAGS, "--num-demos", "3", "--epochs", "1", "--run-dir", run)
    assert result.exit_code == 0, result.output
    recorded = list((tmp_path / "cache" / "demos").glob("push-builtin-*-n3-s0.h5"))
    assert len(recorded) == 1 and RunDir.open(run).config()["demos"] == str(recorded[0])
    few, five = read_demos(recorded[0]), read_demos(longer)
    np.testing.assert_array_equal(few.seeds, five.seeds[:3])
    np.testing.assert_array_equal(few.actions, five.actions[:3])


def _train_disc(pu_prior, steps=400):
    """D on a fixed set A of demonstration pairs against a generator batch that is half A, half
    a distant set B; returns D's mean on the A pairs the generator shares and on B."""
    from dgail.discriminator import Discriminator, DiscriminatorConfig
    from dgail.envs import TaskSpec

    spec = TaskSpec(task="push", env_id="x", obs_dim=25, goal_dim=3, action_dim=4)
    g = torch.Generator().manual_seed(0)
    a_x, a_a = torch.randn(64, 28, generator=g), torch.rand(64, 4, generator=g) * 2 - 1
    b_x, b_a = torch.randn(32, 28, generator=g) + 3.0, torch.rand(32, 4, generator=g) * 2 - 1
    gen_x, gen_a = torch.cat([a_x[:32], b_x]), torch.cat([a_a[:32], b_a])
    disc = Discriminator(spec, DiscriminatorConfig(pu_prior=pu_prior), seed=0)
    for _ in range(steps):
        disc.update(a_x, a_a, gen_x, gen_a)
    d = lambda x, a: torch.sigmoid(disc.logits(x, a)).mean().item()  # noqa: E731
    return d(a_x[:32], a_a[:32]), d(b_x, b_a)


def test_positive_unlabelled_d_keeps_expert_like_generator_pairs_expert():
    """eq. (12) must call the A pairs the generator also produces as often as the demonstrations
    half expert, half fake (D = 1/2 minimises the cross-entropy there); positive-unlabelled with eta = 0.5 (half the generator's pairs expert-like) lets D call them
    expert and still the B pairs fake."""
    bce_a, bce_b = _train_disc(0.0)
    pu_a, pu_b = _train_disc(0.5)
    assert 0.4 < bce_a < 0.6 and bce_b < 0.05, (bce_a, bce_b)
    assert pu_a > 0.9 and pu_b < 0.05, (pu_a, pu_b)


def test_positive_unlabelled_loss_is_the_non_negative_risk():
    from dgail.discriminator import disc_loss

    demo, gen = torch.tensor([2.0, -1.0, 0.5]), torch.tensor([-3.0, 1.0, 0.0])
    sp = torch.nn.functional.softplus
    bce = sp(-demo).mean() + sp(gen).mean()
    assert disc_loss(demo, gen).item() == pytest.approx(bce.item())
    eta = 0.3
    risk = eta * sp(-demo).mean() + max(0.0, (sp(gen).mean() - eta * sp(demo).mean()).item())
    assert disc_loss(demo, gen, eta).item() == pytest.approx(float(risk))
    # clamped at 0 when the generator's pairs look less fake than eta x the demonstrations
    assert disc_loss(demo, torch.full((3,), -9.0), 0.9).item() == pytest.approx(
        0.9 * sp(-demo).mean().item())


def test_dgail_on_few_demonstrations_defaults_to_log_odds_relative_inputs_and_turned_demos():
    from dgail.defaults import few_demos_below

    assert few_demos_below("dgail", "push") == 10_000
    assert few_demos_below("dgail", "pick-and-place") == 1000
    pnp = build_config("dgail", "pick-and-place", {}, demos="x", n_demos=1000)
    assert pnp.disc.reward_form == "d" and pnp.demo_rotate == "none"
    assert build_config("dgail", "push", {}, demos="x", n_demos=1000).disc.reward_form == "logit"
    few = build_config("dgail", "push", {}, demos="x", n_demos=25)
    assert few.disc.reward_form == "logit" and few.loop.ddpg.input_frame == "relative"
    assert few.disc.lr == 2e-4 and few.demo_rotate == "c4"
    for n in (few_demos_below("dgail", "push"), None):  # enough demonstrations, or unknown: the defaults
        many = build_config("dgail", "push", {}, demos="x", n_demos=n)
        assert many.disc.reward_form == "d" and many.loop.ddpg.input_frame == "absolute"
        assert many.disc.lr == 2e-3 and many.demo_rotate == "none"
    given = build_config("dgail", "push", {"reward_form": "d", "disc_lr": 1e-3}, demos="x",
                         n_demos=25)
    assert given.disc.reward_form == "d" and given.loop.ddpg.input_frame == "relative"
    assert given.disc.lr == 1e-3
    paper = build_config("dgail", "push", {}, demos="x", n_demos=25, preset="paper")
    assert paper.disc.reward_form == "d" and paper.loop.ddpg.input_frame == "absolute"
    fd = build_config("ddpgfd", "push", {}, demos="x", n_demos=25)
    assert fd.loop.ddpg.input_frame == "absolute"


def test_bc_on_few_demonstrations_defaults_to_quarter_turned_demonstrations(demo_file, cli,
                                                                            tmp_path):
    from dgail.defaults import few_demos_below

    assert build_config("bc", "push", {}, demos="x", n_demos=25).demo_rotate == "c4"
    for n in (few_demos_below("bc", "push"), None):
        assert build_config("bc", "push", {}, demos="x", n_demos=n).demo_rotate == "none"
    given = build_config("bc", "push", {"demo_rotate": "none"}, demos="x", n_demos=25)
    assert given.demo_rotate == "none"
    assert build_config("ddpgfd", "push", {}, demos="x", n_demos=25).demo_rotate == "none"
    result = cli("train", *BC_FLAGS, "--demos", demo_file, "--epochs", "1",
                 "--run-dir", tmp_path / "r")
    assert result.exit_code == 0, result.output
    assert "6 demonstrations (fewer than 1000): --demo-rotate c4" in result.output
    assert RunDir.open(tmp_path / "r").config()["demo_rotate"] == "c4"


def test_dgail_train_counts_the_file_for_its_few_demonstration_defaults(tmp_path, demo_file, cli):
    import json
    from dgail.data import count_episodes

    assert count_episodes(demo_file) == read_demos(demo_file).n_episodes == 6

    flags = ["--method", "dgail", "--demos", demo_file, "--epochs", "1", "--cycles", "1",
             "--n-envs", "2", "--test-episodes", "2", "--workers", "0", "--updates", "2",
             "--batch-size", "16", "--pretrain-steps", "0"]
    result = cli("train", *flags, "--run-dir", tmp_path / "a")
    assert result.exit_code == 0, result.output
    assert "6 demonstrations (fewer than 10000): --reward-form logit" in result.output
    config = json.loads((tmp_path / "a" / "config.json").read_text())
    assert config["disc"]["reward_form"] == "logit"
    assert config["loop"]["ddpg"]["input_frame"] == "relative"
    assert config["disc"]["lr"] == 2e-4 and "--disc-lr 0.0002" in result.output
    assert config["demo_rotate"] == "c4" and "--demo-rotate c4" in result.output
    result = cli("train", *flags, "--reward-form", "d", "--run-dir", tmp_path / "b")
    config = json.loads((tmp_path / "b" / "config.json").read_text())
    assert result.exit_code == 0 and config["disc"]["reward_form"] == "d"


def test_standardised_log_odds_reward_keeps_the_ranking_at_unit_scale():
    from dgail.discriminator import DiscriminatorConfig, reward_from_logit

    logit = torch.tensor([-40.0, -35.0, -30.0, -45.0])  # D is sure every pair is fake
    assert torch.all(reward_from_logit(logit, "d") < 1e-12)  # D's own reward: ~0 for all
    z = reward_from_logit(logit, "logit-std")
    assert torch.equal(torch.argsort(z), torch.argsort(logit))
    assert z.mean().item() == pytest.approx(0.0, abs=1e-6)
    assert z.std().item() == pytest.approx(1.0, abs=1e-5)
    lo, hi = DiscriminatorConfig(reward_form="logit-std").return_range(0.98)
    assert lo == -hi and hi == pytest.approx(30.0 / 0.02)


def test_reward_clip_bounds_the_log_odds_and_the_td_targets():
    from dgail.discriminator import DiscriminatorConfig, reward_from_logit

    logit = torch.tensor([-600.0, -12.0, 0.5, 3.0, 250.0])
    clipped = reward_from_logit(logit, "logit", clip=10.0)
    assert clipped.tolist() == [-10.0, -10.0, 0.5, 3.0, 10.0]
    assert torch.equal(reward_from_logit(logit, "logit"), logit)  # 0: off
    lo, hi = DiscriminatorConfig(reward_form="logit", reward_clip=10.0).return_range(0.98)
    assert (lo, hi) == (pytest.approx(-500.0), pytest.approx(500.0))
    # D's own reward lies in [0, 1]: a wider clip leaves its range as it is
    assert DiscriminatorConfig(reward_clip=50.0).return_range(0.98) == (0.0, pytest.approx(50.0))


def test_reward_clip_is_an_option_recorded_in_the_config(tmp_path, demo_file, cli):
    import json

    flags = ("--method", "dgail", "--demos", demo_file, "--epochs", "1", "--cycles", "1",
             "--n-envs", "1", "--updates", "1", "--pretrain-steps", "0", "--test-episodes", "1",
             "--workers", "0", "--success-reward", "0")  # the file's failures: no bonus
    result = cli("train", *flags, "--reward-clip", "20", "--disc-input-noise", "0.2",
                 "--run-dir", tmp_path / "a")
    config = json.loads((tmp_path / "a" / "config.json").read_text())
    assert result.exit_code == 0, result.output
    assert config["disc"]["reward_clip"] == 20.0 and config["disc"]["input_noise"] == 0.2
    assert config["loop"]["ddpg"]["target_clip"] == [pytest.approx(-1000.0), pytest.approx(1000.0)]
    result = cli("train", *flags, "--reward-clip", "-1", "--run-dir", tmp_path / "b")
    assert result.exit_code == 2 and "reward_clip" in result.output
    assert not (tmp_path / "b").exists()


def test_report_labels_log_odds_runs_apart_from_d_reward_runs():
    """Experiment IV's lines are per label: dgail with D's reward and with its log-odds (the
    few-demo default), or runs on turned demonstrations, must not be averaged as seeds of one
    line."""
    from pathlib import Path

    from dgail.report import RunInfo

    def label(form):
        return RunInfo(Path("r"), "dgail", "push", 0, 20.0, 1.0, 25, "relative",
                       options={"disc.reward_form": form}).label

    assert [label(f) for f in ("d", "logit", "logit-std")] == [
        "dgail relative", "dgail relative log-odds", "dgail relative log-odds-std"]
    turned = RunInfo(Path("r"), "bc", "push", 0, None, None, 25, "relative",
                     options={"demo_rotate": "c4"})
    assert turned.label == "bc relative turned-c4"


def test_disc_input_noise_blurs_what_d_can_separate_and_comes_from_the_callers_rng():
    """Instance noise on D's training inputs: with a large std D cannot learn to tell two
    distinct input clouds apart, without noise it does; the noise comes from the caller's
    generator, so the same seed draws the same noise."""
    from dgail.discriminator import Discriminator, DiscriminatorConfig
    from dgail.envs import task_spec
    from dgail.errors import DgailError

    spec = task_spec("push")
    demo_x, gen_x = torch.full((64, spec.input_dim), 0.5), torch.full((64, spec.input_dim), -0.5)
    demo_a, gen_a = torch.full((64, spec.action_dim), 0.2), torch.full((64, spec.action_dim), -0.2)
    logit_gap = {}
    for std in (0.0, 20.0):
        disc = Discriminator(spec, DiscriminatorConfig(input_noise=std), seed=0)
        rng = np.random.default_rng(0)
        for _ in range(200):
            disc.update(demo_x, demo_a, gen_x, gen_a, rng=rng)
        with torch.no_grad():
            gap = disc.logits(demo_x[:1], demo_a[:1]) - disc.logits(gen_x[:1], gen_a[:1])
        logit_gap[std] = float(gap)
    assert logit_gap[0.0] > 5.0 and abs(logit_gap[20.0]) < logit_gap[0.0] / 4
    disc = Discriminator(spec, DiscriminatorConfig(input_noise=0.3), seed=0)
    first = disc.draw_noise(np.random.default_rng(5), 10)
    again = disc.draw_noise(np.random.default_rng(5), 10)
    assert all(torch.equal(a, b) for a, b in zip(first, again))
    assert first[0].shape == (10, spec.input_dim) and first[1].shape == (10, spec.action_dim)
    assert 0.2 < float(first[0].std()) < 0.4
    off = Discriminator(spec, DiscriminatorConfig(), seed=0)
    assert off.draw_noise(np.random.default_rng(5), 10) is None
    with pytest.raises(DgailError, match="input_noise"):
        DiscriminatorConfig(input_noise=-0.1)


def _all_transitions(demo_file):
    from dgail.replay import demo_replay

    buffer, _ = demo_replay(read_demos(demo_file), "push", None)
    n, horizon = len(buffer), buffer.horizon
    ep, t = np.repeat(np.arange(n), horizon), np.tile(np.arange(horizon), n)
    from dgail.replay import Draw

    return buffer.gather(Draw(ep, t, np.zeros(len(ep), bool), t + 1))


def test_quarter_turned_demonstrations_keep_their_geometry_and_their_physics(demo_file):
    """A demonstration turned about the vertical axis through its block is one for the turned
    goal: block where it was, heights, gripper opening and goal distances (so rewards) kept,
    the observation's relative position consistent; and the gripper still moves the way its
    action says (the action->displacement response fitted on the recorded rows predicts the
    turned rows as well: a sign error in turning the action would make it predict -displacement).
    Turning back by the opposite angles gives the recorded rows."""
    from dgail.symmetry import draw_angles, rotate_transitions

    rec = _all_transitions(demo_file)
    angles = draw_angles("c4", len(rec["obs"]), np.random.default_rng(0))
    assert set(np.round(angles / (np.pi / 2)).astype(int)) == {0, 1, 2, 3}
    rot = rotate_transitions(rec, angles)
    o, r = rec["obs"], rot["obs"]
    assert np.allclose(r[:, 3:6], o[:, 3:6])                       # the pivot: the block at t
    assert np.allclose(r[:, [2, 5, 8, 9, 10]], o[:, [2, 5, 8, 9, 10]])  # heights, gripper state
    assert np.allclose(r[:, 6:9], r[:, 3:6] - r[:, 0:3], atol=1e-5)
    dist = lambda b: np.linalg.norm(b["goal"] - b["ag_next"], axis=1)  # noqa: E731
    assert np.allclose(dist(rot), dist(rec), atol=1e-5)
    assert np.allclose(np.linalg.norm(rot["action"][:, :2], axis=1),
                       np.linalg.norm(rec["action"][:, :2], axis=1), atol=1e-6)
    turned = np.abs(np.sin(angles)) > 0.5
    assert not np.allclose(r[turned][:, 0:2], o[turned][:, 0:2])

    def response(b, action):
        """Gripper displacement in the plane against the action and the gripper's velocity."""
        x = np.c_[action[:, :2], b["obs"][:, 20:22], np.ones(len(action))]
        return x, b["obs_next"][:, :2] - b["obs"][:, :2]

    x, y = response(rec, rec["action"])
    fit, *_ = np.linalg.lstsq(x, y, rcond=None)
    assert fit[0, 0] > 0 and fit[1, 1] > 0  # the gripper moves where its action points
    err = lambda x, y: np.mean((x @ fit - y) ** 2)  # noqa: E731
    xr, yr = response(rot, rot["action"])
    ninety = np.c_[-rot["action"][:, 1], rot["action"][:, 0]]  # the action a quarter turn off
    assert err(xr, yr) < 5 * err(x, y)
    assert err(xr, yr) < err(xr, -yr) / 5                       # mirrored: 15x worse here
    assert err(xr, yr) < err(response(rot, ninety)[0], yr) / 2  # a quarter turn off: 3x

    back = rotate_transitions(rot, -angles)
    for key in ("obs", "obs_next", "goal", "ag", "ag_next", "action"):
        assert np.allclose(back[key], rec[key], atol=1e-5), key


def test_any_angle_clips_turned_actions_to_the_action_box(demo_file):
    from dgail.symmetry import draw_angles, rotate_transitions

    rec = _all_transitions(demo_file)
    angles = draw_angles("so2", len(rec["obs"]), np.random.default_rng(1))
    rot = rotate_transitions(rec, angles)
    assert np.abs(rot["action"]).max() <= 1.0
    assert np.allclose(rot["action"][:, 2:], rec["action"][:, 2:])
    assert np.allclose(rot["obs"][:, 6:9], rot["obs"][:, 3:6] - rot["obs"][:, 0:3], atol=1e-5)


@pytest.mark.parametrize("method", ["bc", "dgail", "ddpgfd"])
def test_demo_rotate_trains_is_recorded_and_a_bad_mode_is_exit_2(method, tmp_path, demo_file, cli):
    """Every method that learns from demonstration pairs takes --demo-rotate; it changes what
    it learns (other weights than without it, same seed)."""
    flags = ["--method", method, "--demos", demo_file, "--epochs", "1", "--cycles", "1",
             "--n-envs", "2", "--test-episodes", "2", "--workers", "0", "--updates", "3",
             "--batch-size", "16"]
    if method == "dgail":
        flags += ["--pretrain-steps", "4"]
    runs = {}
    for mode in ("none", "so2"):
        run = tmp_path / mode
        result = cli("train", *flags, "--demo-rotate", mode, "--run-dir", run)
        assert result.exit_code == 0, result.output
        assert RunDir.open(run).config()["demo_rotate"] == mode
        runs[mode], _ = read_checkpoint(run / "checkpoints" / "last.safetensors")
    actor = [k for k in runs["none"] if k.startswith("module/actor/")]
    assert actor and not all(torch.equal(runs["none"][k], runs["so2"][k]) for k in actor)
    result = cli("train", *flags, "--demo-rotate", "c3", "--run-dir", tmp_path / "bad")
    assert result.exit_code == 2 and "demo_rotate must be one of" in result.output
    assert not (tmp_path / "bad").exists()


def test_dgail_train_without_demos_trains_on_its_own_number_of_the_builtin_experts(
        tmp_path, monkeypatch, cli):
    """`dgail train` (dgail) without --demos or --num-demos learns from METHOD_NUM_DEMOS['dgail']
    episodes of the builtin expert, at the defaults for that many: from a cached recording of
    DEFAULT_NUM_DEMOS its first episodes, recording nothing new."""
    import dgail.defaults as defaults
    import dgail.methods as methods

    monkeypatch.setenv("DGAIL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(defaults, "DEFAULT_NUM_DEMOS", 5)
    monkeypatch.setitem(defaults.METHOD_NUM_DEMOS, "dgail", 3)
    cached = methods.default_demos("push", 5)
    run = tmp_path / "run"
    result = cli("train", "--cycles", "2", "--n-envs", "2", "--test-episodes", "2", "--workers",
                 "0", "--updates", "2", "--batch-size", "16", "--buffer-episodes", "20",
                 "--pretrain-steps", "0", "--epochs", "1", "--run-dir", run)
    assert result.exit_code == 0, result.output
    assert "the first 3 of 5 episodes of the builtin expert" in result.output
    config = RunDir.open(run).config()
    assert config["demos"] == str(cached) and config["num_demos"] == 3
    assert config["disc"]["reward_form"] == "logit" and config["demo_rotate"] == "c4"
    assert sorted(p.name for p in (tmp_path / "cache" / "demos").glob("*.h5")) == [cached.name]
