"""The compiled learning iteration (dgail.fused, `--compile`) against the eager path: both run
the same loss functions, on the same parameters (the eager one with autograd and
torch.optim.Adam, the compiled one with torch.func.grad and Adam written out in one graph).

On each default combination (`dgail train`'s defaults for an expert file, for a keyboard-style
file, which add the success bonus, and for 25 demonstrations) the two agree within 1e-6
(float32): every metric of four iterations (the critic's loss, a mean of squared TD errors,
within 2e-6), the gradients after the first, and its parameters but where a gradient is of the
order of Adam's eps (see the test). On the other options, over four iterations: metrics within rtol
1e-4, Adam moments within rtol 1e-3 or 1e-6 absolute (the BC weight of 1000 scales their
rounding), parameters within 1e-4 absolute, a tenth of one Adam step at lr 1e-3 (Adam divides
each gradient by its running size, so where a gradient is ~0 its rounding moves the step by up to
a few % of lr: the fused kernels sum in another order)."""

import numpy as np
import pytest
import torch

from dgail.configs import to_dict
from dgail.data import read_demos
from dgail.methods import build_config
from dgail.runs import RunDir

import helpers

TINY = {**helpers.TINY, "matmul_dtype": "float32", "batch_size": 64}


def _state(trainer, nets):
    out = {f"{n}.{k}": v.clone() for n, net in nets.items() for k, v in net.state_dict().items()}
    for name, opt in {**trainer.agent.optimizers(), **getattr(trainer, "_opts", {})}.items():
        for i, st in enumerate(opt.state.values()):
            out.update({f"opt.{name}.{i}.{k}": v.clone() for k, v in st.items()})
    return out


def _compare(ref_metrics, fused_metrics, ref_state, fused_state):
    for ref, fused in zip(ref_metrics, fused_metrics):
        assert ref.keys() == fused.keys()
        for key in ref:
            assert float(fused[key]) == pytest.approx(float(ref[key]), rel=1e-4, abs=1e-6), key
    assert ref_state.keys() == fused_state.keys()
    for key in ref_state:
        moment = key.startswith("opt.")
        torch.testing.assert_close(fused_state[key], ref_state[key], rtol=1e-3 if moment else 0,
                                   atol=1e-6 if moment else 1e-4,
                                   msg=lambda m, key=key: f"{key}: {m}")


@pytest.fixture(scope="module")
def keyboard_file(tmp_path_factory):
    """Twelve real push episodes of the keyboard-style demonstrator (slow; some fail)."""
    from dgail.recording.experts import RecordConfig, record_demos

    path = tmp_path_factory.mktemp("kbd") / "keyboard.h5"
    return record_demos(RecordConfig("push", 12, expert="keyboard", n_envs=12, workers=0), path)


def _trainers(method, tmp_path, demo_file, options, make_config=None):
    """(eager, compiled) trainers of `method` with TINY and `options` (or make_config(compiled)'s
    config), their replays holding the demonstrations' episodes."""
    made = []
    for compiled in (False, True):
        config = (make_config(compiled) if make_config is not None else
                  build_config(method, "push", {**TINY, **options, "compile_updates": compiled},
                               demos="x"))
        if method == "dgail":
            from dgail.algos.dgail import DGAIL

            trainer = DGAIL(config.resolved(), RunDir.create(tmp_path / f"r{compiled}",
                                                             to_dict(config)),
                            read_demos(demo_file))
        elif method == "ddpgfd":
            from dgail.algos.ddpgfd import DDPGfD

            trainer = DDPGfD(config, RunDir.create(tmp_path / f"r{compiled}", to_dict(config)),
                             read_demos(demo_file))
        else:
            from dgail.algos.ddpg_her import DDPGHER

            trainer = DDPGHER(config, RunDir.create(tmp_path / f"r{compiled}", to_dict(config)))
        demos = read_demos(demo_file).episode_arrays()
        trainer.replay.store({k: demos[k] for k in trainer.replay.data})
        trainer.agent.update_normalizers(demos["observation"], demos["desired_goal"])
        made.append(trainer)
    return made


@pytest.mark.slow
@pytest.mark.parametrize("options", [
    # the paper preset's eq. (16): actor on the exploration rows, IM loss on them
    {"actor_on_demos": False, "im_rows": "all", "bc_weight": 0.0, "pretrain_steps": 0},
    # its open readings: a saturating -log D, D's generator pairs (s, mu(s))
    {"actor_on_demos": False, "im_rows": "all", "bc_weight": 0.0, "pretrain_steps": 0,
     "log_eps": 1e-8, "disc_gen_action": "policy"},
    # the dgail train defaults: actor on both halves, IM on demo rows, BC with the Q-filter,
    # rewards and the action-loss mean from the stored actions
    {"bc_weight": 1000.0, "q_filter": True, "im_rows": "demos", "pretrain_steps": 0,
     "reward_action": "stored", "action_loss_mean": "stored", "disc_updates": 2},
    # a positive-unlabelled discriminator with the logit reward; the standardised logit
    {"bc_weight": 1000.0, "im_rows": "demos", "pretrain_steps": 0, "pu_prior": 0.5,
     "reward_form": "logit"},
    {"bc_weight": 1000.0, "im_rows": "demos", "pretrain_steps": 0, "reward_form": "logit-std"},
    # the log-odds clipped to a range the untrained D's logits exceed
    {"bc_weight": 1000.0, "im_rows": "demos", "pretrain_steps": 0, "reward_form": "logit",
     "reward_clip": 0.01},
])
def test_compiled_dgail_iterations_match_the_eager_reference(tmp_path, demo_file, options):
    _compare_dgail(tmp_path, demo_file, options, iterations=4)


@pytest.mark.slow
def test_compiled_dgail_with_d_on_the_demonstration_states_matches_the_eager_reference(
        tmp_path, demo_file):
    """`--disc-gen-action demo-states`: both halves of D's batch share their states, so most of
    D's gradient cancels to ~0, where Adam scales rounding up (module docstring): two
    iterations agree within the tolerances, the fourth's critic loss by ~2e-3 relative."""
    _compare_dgail(tmp_path, demo_file, {"bc_weight": 1000.0, "im_rows": "demos",
                                         "pretrain_steps": 0, "disc_updates": 2,
                                         "disc_gen_action": "demo-states"}, iterations=2)


def _run_dgail(ref, fused, iterations, after=None):
    """Both trainers' metrics per iteration and their states (after `after` iterations if
    given, else at the end), from the same batches."""
    assert fused.compiled is not None and ref.compiled is None
    results = []
    for trainer in (ref, fused):
        trainer.rng = np.random.default_rng(4)
        nets = {**trainer.agent.modules(), "disc": trainer.disc.net}
        trainer._opts = {"disc": trainer.disc.opt}
        if trainer.success is not None:
            nets["success"], trainer._opts["success"] = trainer.success.net, trainer.success.opt
        batches = trainer.sample_batches(iterations)
        if trainer.config.minibatch_per == "cycle":  # one minibatch and its reward, N times
            gen, demo = batches[0]
            reward = trainer.reward_of(trainer.joined(gen, demo))
            batches = [(gen, demo)] * iterations
        else:
            reward = None
        metrics, state = [], None
        for i, (gen, demo) in enumerate(batches):
            metrics.append(trainer.learn(gen, demo, reward))
            if i + 1 == after:
                state = _state(trainer, nets)
        results.append((metrics, state if state is not None else _state(trainer, nets)))
    return results


def _compare_dgail(tmp_path, demo_file, options, iterations):
    results = _run_dgail(*_trainers("dgail", tmp_path, demo_file, options), iterations)
    _compare(results[0][0], results[1][0], results[0][1], results[1][1])


DEFAULT_FILES = ("expert", "keyboard", "25 demos")


def _default_config(kind, compiled, keyboard_file):
    """`dgail train`'s config for a file of `kind` (TINY's loop, batches of 64, float32)."""
    from dgail.resolve import resolve_training

    options = {**TINY, "compile_updates": compiled}
    if kind == "expert":  # 10 000 push episodes or more: the dgail train defaults alone
        return build_config("dgail", "push", options, demos="x")
    if kind == "25 demos":  # fewer than 10 000: the few-demonstration defaults too
        return build_config("dgail", "push", options, demos="x", n_demos=25)
    # the keyboard-style demonstrator's: idle steps skipped, the success bonus (and, 12 of
    # them, the few-demonstration defaults)
    plan = resolve_training("dgail", keyboard_file, epochs=1, seed=0, **options)
    assert plan.config.success_reward > 0 and plan.config.demo_idle == "skip"
    return plan.config


@pytest.mark.slow
@pytest.mark.parametrize("kind", DEFAULT_FILES)
def test_compiled_dgail_agrees_with_the_eager_path_on_each_default_combination(
        tmp_path, demo_file, keyboard_file, kind):
    """Within 1e-6 (float32; the critic's loss, a mean of squares, 2e-6): every metric of four
    iterations, and after the first one the
    Adam moments (there (1 - beta1) g and (1 - beta2) g^2: the gradients) and the parameters,
    but for the few entries whose gradient is of the order of Adam's eps (1e-8), where the step
    lr g / (|g| + eps) turns the gradient's rounding into up to a few % of lr (here at most 6
    of 65 536 entries of a layer, by up to 1.2e-5): those within 1e-4, a tenth of lr."""
    file = keyboard_file if kind == "keyboard" else demo_file
    ref, fused = _trainers("dgail", tmp_path, file, {},
                           lambda compiled: _default_config(kind, compiled, keyboard_file))
    assert (ref.success is not None) == (kind == "keyboard")
    (ref_metrics, ref_state), (fused_metrics, fused_state) = _run_dgail(ref, fused, 4, after=1)
    apart = {}
    for i, (ref_m, fused_m) in enumerate(zip(ref_metrics, fused_metrics)):
        assert ref_m.keys() == fused_m.keys()
        for key in ref_m:
            # the critic's loss squares the TD errors, which doubles their relative error:
            # 1e-6 on the errors is 2e-6 on it (1.1e-6 measured on the keyboard file's)
            tol = 2e-6 if key == "loss/critic" else 1e-6
            a, b = float(ref_m[key]), float(fused_m[key])
            if abs(a - b) > tol * max(abs(a), 1.0):
                apart[(i, key)] = (a, b, abs(a - b) / max(abs(a), 1.0))
    assert not apart, apart
    assert ref_state.keys() == fused_state.keys()
    for key, ref_value in ref_state.items():
        if key.startswith("opt."):
            torch.testing.assert_close(fused_state[key], ref_value, rtol=1e-6, atol=1e-6,
                                       msg=lambda m, key=key: f"{key}: {m}")
            continue
        diff = (fused_state[key] - ref_value).abs()
        apart = diff > 1e-6 + 1e-6 * ref_value.abs()
        assert int(apart.sum()) <= max(1, apart.numel() // 1000), (key, int(apart.sum()))
        assert float(diff.max()) <= 1e-4, (key, float(diff.max()))


@pytest.mark.slow
def test_compiled_dgail_runs_the_options_it_once_refused(tmp_path, demo_file):
    """D(s|g) (`--disc-sees state`), instance noise on D's inputs (drawn on the host in the
    eager order) and Algorithm 1's one minibatch and reward per cycle (`--minibatch-per
    cycle`), together."""
    _compare_dgail(tmp_path, demo_file, {"bc_weight": 1000.0, "im_rows": "demos",
                                         "pretrain_steps": 0, "disc_sees": "state",
                                         "disc_input_noise": 0.1, "minibatch_per": "cycle",
                                         "disc_updates": 2}, iterations=4)


@pytest.mark.slow
def test_compiled_dgail_runs_the_goal_gap_success_bonus(tmp_path, keyboard_file):
    """The success classifier of the goal gap (`--success-inputs goals`) paying the generator's
    relabelled rows (`--gen-relabel`), on the keyboard-style file (both labels)."""
    _compare_dgail(tmp_path, keyboard_file, {"bc_weight": 1000.0, "im_rows": "demos",
                                             "pretrain_steps": 0, "success_reward": 20.0,
                                             "success_inputs": "goals", "gen_relabel": 0.5},
                   iterations=4)


@pytest.mark.slow
def test_compiled_dgail_runs_the_growing_expert_set(tmp_path, keyboard_file):
    """`--self-demos`: a quarter of each demonstration batch from the generator's judged
    episodes (here three of the replay's), the classifier's loss weighted to the file's rows."""
    ref, fused = _trainers("dgail", tmp_path, keyboard_file, {
        "bc_weight": 1000.0, "im_rows": "demos", "pretrain_steps": 0, "success_reward": 20.0,
        "success_inputs": "goals", "self_demos": 0.25})
    for trainer in (ref, fused):
        trainer.self_demo_ids = [0, 1, 2]
    results = _run_dgail(ref, fused, 4)
    _compare(results[0][0], results[1][0], results[0][1], results[1][1])


def test_the_gradient_penalty_is_refused_with_its_reason(tmp_path, demo_file):
    from dgail.errors import DgailError

    with pytest.raises(DgailError, match="gradient penalty: it differentiates D's input "
                                         "gradient a second time"):
        _trainers("dgail", tmp_path, demo_file, {"grad_penalty": 10.0})


@pytest.mark.slow
@pytest.mark.parametrize("method,options", [
    ("ddpg-her", {}),
    ("ddpgfd", {"bc_weight": 1000.0, "q_filter": True}),  # DDPGfD's BC term with the Q-filter
])
def test_compiled_ddpg_her_updates_match_the_eager_reference(tmp_path, demo_file, method,
                                                             options):
    ref, fused = _trainers(method, tmp_path, demo_file, options)
    results = []
    for trainer in (ref, fused):
        trainer.rng = np.random.default_rng(4)
        batches = trainer.agent.to_batch(trainer.sample_batch(4))
        from dgail.offpolicy import split_batch

        metrics = [trainer.update(batch) for batch in split_batch(batches, 4)]
        results.append((metrics, _state(trainer, trainer.agent.modules())))
    _compare(results[0][0], results[1][0], results[0][1], results[1][1])


@pytest.mark.slow
@pytest.mark.parametrize("method", ["dgail", "ddpg-her"])
def test_compiled_bfloat16_iterations_match_the_eager_autocast_reference(tmp_path, demo_file,
                                                                         method):
    """bfloat16 hidden layers (the CLI's default on CPUs with AMX): the compiled graph casts as
    CPU autocast does; the two round differently where the compiler keeps a value in float32,
    so the tolerance is bfloat16's (2-3 significant digits): metrics within 5 %; parameters
    never further apart than Adam's bound of one lr (1e-3) per iteration, and fewer than 1 % of
    them more than 1e-4 apart (a wrong gradient would move most of them by ~lr)."""
    options = {"matmul_dtype": "bfloat16",
               **({"actor_on_demos": False, "im_rows": "all", "bc_weight": 0.0,
                   "pretrain_steps": 0} if method == "dgail" else {})}
    ref, fused = _trainers(method, tmp_path, demo_file, options)
    results = []
    for trainer in (ref, fused):
        trainer.rng = np.random.default_rng(4)
        if method == "dgail":
            metrics = [trainer.learn(gen, demo) for gen, demo in trainer.sample_batches(4)]
        else:
            from dgail.offpolicy import split_batch

            batches = split_batch(trainer.agent.to_batch(trainer.sample_batch(4)), 4)
            metrics = [trainer.update(batch) for batch in batches]
        results.append((metrics, {f"{n}.{k}": v.clone() for n, net in
                                  trainer.agent.modules().items()
                                  for k, v in net.state_dict().items()}))
    for ref_m, fused_m in zip(results[0][0], results[1][0]):
        for key in ref_m:
            assert float(fused_m[key]) == pytest.approx(float(ref_m[key]), rel=5e-2, abs=1e-3), key
    for key, value in results[0][1].items():
        diff = (results[1][1][key] - value).abs()
        assert diff.max() <= 4 * 1e-3, key
        assert (diff > 1e-4).float().mean() < 0.01, key


@pytest.mark.slow
def test_train_compile_through_the_cli_records_it_and_resumes(tmp_path, demo_file, cli):
    import json

    run = tmp_path / "run"
    flags = ["--cycles", "1", "--n-envs", "2", "--updates", "3", "--batch-size", "32",
             "--test-episodes", "2", "--workers", "0", "--pretrain-steps", "0"]
    result = cli("train", "--method", "dgail", "--demos", demo_file, "--compile", "--epochs", "1",
                 *flags, "--run-dir", run)
    assert result.exit_code == 0, result.output
    assert json.loads((run / "config.json").read_text())["loop"]["ddpg"]["compile_updates"]
    result = cli("train", "--resume", run, "--epochs", "2")
    assert result.exit_code == 0, result.output
    assert len((run / "metrics.csv").read_text().splitlines()) == 3
    # a method without the compiled path refuses the option before writing anything
    refused = cli("train", "--method", "bc", "--demos", demo_file, "--compile", "--epochs", "1",
                  "--run-dir", tmp_path / "bc")
    assert refused.exit_code == 2 and not (tmp_path / "bc").exists()
