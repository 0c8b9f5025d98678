"""`--device`: resolution, the device recorded and changed on resume, every update's tensors on
the run's device (checked on torch's 'meta' device, which refuses to mix with CPU tensors), and,
where CUDA is present, a real run on it loaded back on the CPU."""

import json

import numpy as np
import pytest
import torch

from dgail.configs import to_dict
from dgail.data import read_demos
from dgail.device import resolve_device
from dgail.errors import DgailError
from dgail.methods import build_config
from dgail.runs import RunDir

TINY = {"cycles": 1, "n_envs": 2, "test_episodes": 2, "buffer_episodes": 20, "workers": 0,
        "matmul_dtype": "float32", "batch_size": 16}
TINY_FLAGS = ["--epochs", "1", "--cycles", "1", "--n-envs", "2", "--test-episodes", "2",
              "--updates", "2", "--batch-size", "16", "--workers", "0", "--pretrain-steps", "0"]
CUDA = torch.cuda.is_available()


def test_device_names_resolve_or_are_refused():
    assert resolve_device("cpu") == "cpu" and resolve_device(None) == "cpu"
    assert resolve_device("auto") == ("cuda" if CUDA else "cpu")
    assert resolve_device("auto", cuda_ok=False) == "cpu"
    for bad in ("tpu", "cuda:x", "gpu0"):
        with pytest.raises(DgailError, match="--device must be"):
            resolve_device(bad)
    with pytest.raises(DgailError, match="CPU only"):
        resolve_device("cuda", cuda_ok=False)
    if not CUDA:
        with pytest.raises(DgailError, match="no CUDA device"):
            resolve_device("cuda:0")


def test_train_records_the_device_and_a_resume_may_change_it(tmp_path, demo_file, cli):
    run = tmp_path / "run"
    result = cli("train", "--demos", demo_file, *TINY_FLAGS, "--device", "auto", "--run-dir", run)
    assert result.exit_code == 0, result.output
    assert json.loads((run / "config.json").read_text())["loop"]["device"] == (
        "cuda" if CUDA else "cpu")
    result = cli("train", "--resume", run, "--epochs", "2", "--device", "cpu")
    assert result.exit_code == 0, result.output
    assert len(RunDir.open(run).metrics()) == 2
    result = cli("train", "--demos", demo_file, *TINY_FLAGS, "--device", "tpu",
                 "--run-dir", tmp_path / "bad")
    assert result.exit_code == 2 and "--device must be" in result.output
    assert not (tmp_path / "bad").exists()
    result = cli("train", "--method", "sgail", "--demos", demo_file, "--device", "cuda",
                 "--run-dir", tmp_path / "bad")
    assert result.exit_code == 2 and not (tmp_path / "bad").exists()


@pytest.fixture
def meta_checks(monkeypatch):
    """Run updates on torch's 'meta' device: shapes only. Any operation that mixes a meta tensor
    with a CPU one (a tensor made without the run's device) raises, and so does anything that
    would make the host wait for a GPU within an update: reading a number (.item(), bool(),
    .tolist()) or indexing by a boolean mask (its size depends on the data)."""

    def no_sync(name):
        real = getattr(torch.Tensor, name)

        def guarded(t, *args, **kwargs):
            if t.is_meta:
                raise AssertionError(f"Tensor.{name} in an update: a host sync on a GPU")
            return real(t, *args, **kwargs)

        monkeypatch.setattr(torch.Tensor, name, guarded)

    for name in ("item", "__bool__", "tolist"):
        no_sync(name)
    yield


def _fill(trainer, demo_file):
    demos = read_demos(demo_file).episode_arrays()
    trainer.replay.store({k: demos[k] for k in trainer.replay.data})
    trainer.agent.update_normalizers(demos["observation"], demos["desired_goal"])


@pytest.mark.parametrize("options", [
    {},  # dgail's defaults: BC with the Q-filter, IM on demo rows, actor on both halves
    {"actor_on_demos": False, "bc_weight": 0.0, "pretrain_steps": 0, "im_rows": "all",
     "disc_gen_action": "policy", "log_eps": 1e-8},  # the paper's eq. (16) and its readings
    {"disc_input_noise": 0.3, "reward_form": "logit-std", "grad_penalty": 1.0},
])
def test_dgail_iterations_keep_every_tensor_on_the_device_and_never_wait_for_it(
        options, tmp_path, demo_file, meta_checks):
    from dgail.algos.dgail import DGAIL

    config = build_config("dgail", "push", {**TINY, **options, "device": "meta"},
                          demos="x").resolved()
    trainer = DGAIL(config, RunDir.create(tmp_path / "r", to_dict(config)), read_demos(demo_file))
    _fill(trainer, demo_file)
    nets = [*trainer.agent.modules().values(), trainer.disc.net]
    assert all(p.is_meta for net in nets for p in net.parameters())
    for gen, demo in trainer.sample_batches(2):
        assert all(v.is_meta for v in (*gen.values(), *demo.values()))
        trainer.learn(gen, demo)
    trainer.agent.soft_update()
    trainer.agent.bc_step(trainer.agent.to_batch(trainer.gather_demos(
        trainer.demo_buffer.draw(8, trainer.rng, 0.0))))
    for opt in (*trainer.agent.optimizers().values(), trainer.disc.opt):
        assert all(t.is_meta for state in opt.state.values() for k, t in state.items()
                   if k != "step" and torch.is_tensor(t))


@pytest.mark.parametrize("method", ["ddpg-her", "ddpgfd"])
def test_her_updates_keep_every_tensor_on_the_device_and_never_wait_for_it(
        method, tmp_path, demo_file, meta_checks):
    from dgail.methods import get_method

    config = build_config(method, "push", {**TINY, "device": "meta", "updates": 2}, demos="x")
    spec = get_method(method)
    trainer = spec.make_trainer(spec.finalize(config), RunDir.create(tmp_path / "r",
                                                                     to_dict(config)),
                                read_demos(demo_file))
    _fill(trainer, demo_file)
    for _ in range(2):
        batch = trainer.agent.to_batch(trainer.sample_batch())
        assert all(v.is_meta for v in batch.values())
        trainer.update(batch)
    trainer.agent.soft_update()


@pytest.mark.skipif(not CUDA, reason="needs a CUDA device (bench/gpu_check.sh runs it there)")
def test_a_cuda_run_trains_resumes_on_the_cpu_and_its_policy_loads_anywhere(tmp_path, demo_file,
                                                                           cli):
    from dgail.checkpoints import PolicyCheckpoint

    run = tmp_path / "run"
    for compiled in ([], ["--compile"]):
        target = run.with_name(f"run{len(compiled)}")
        result = cli("train", "--demos", demo_file, *TINY_FLAGS, *compiled, "--device", "cuda",
                     "--run-dir", target)
        assert result.exit_code == 0, result.output
        assert json.loads((target / "config.json").read_text())["loop"]["device"] == "cuda"
        result = cli("train", "--resume", target, "--epochs", "2", "--device", "cpu")
        assert result.exit_code == 0, result.output
        result = cli("train", "--resume", target, "--epochs", "3", "--device", "cuda")
        assert result.exit_code == 0, result.output
        assert len(RunDir.open(target).metrics()) == 3
        policy = PolicyCheckpoint(target / "checkpoints" / "last.safetensors")
        obs = read_demos(demo_file)
        assert np.isfinite(policy.act(obs.observations[:, 0], obs.desired_goals[:, 0])).all()


def test_eval_records_its_device_and_versions_and_refuses_a_missing_gpu(tmp_path, demo_file,
                                                                         cli):
    import gymnasium
    import gymnasium_robotics
    import mujoco

    import dgail

    versions = {"dgail": dgail.__version__, "torch": torch.__version__,
                "mujoco": mujoco.__version__, "gymnasium": gymnasium.__version__,
                "gymnasium_robotics": gymnasium_robotics.__version__,
                "numpy": np.__version__}
    few = ["--episodes", "2", "--n-envs", "2", "--workers", "0"]
    for extra in ([], ["--mse", "--demos", demo_file]):
        out = tmp_path / f"eval{len(extra)}.json"
        result = cli("eval", "builtin:dgail-push", *few, *extra, "--json", out)
        assert result.exit_code == 0, result.output
        doc = json.loads(out.read_text())
        assert doc["device"] == "cpu" and doc["versions"] == versions
    result = cli("eval", "builtin:dgail-push", *few, "--device", "tpu")
    assert result.exit_code == 2 and "--device must be" in result.output
    if not CUDA:
        for name in ("cuda", "cuda:1"):
            result = cli("eval", "builtin:dgail-push", *few, "--device", name, "--json",
                         tmp_path / "gpu.json")
            assert result.exit_code == 2, result.output
            assert f"--device {name}: torch sees no CUDA device" in result.output
        assert not (tmp_path / "gpu.json").exists()


def test_the_per_step_torch_actor_acts_as_the_numpy_one(demo_file):
    """The path `dgail eval --device cuda` takes (DeviceActor), here on the CPU."""
    from dgail.checkpoints import DeviceActor, PolicyCheckpoint, resolve_policy_path

    policy = PolicyCheckpoint(resolve_policy_path("builtin:dgail-push"))
    assert policy.on_device("cpu") is policy
    demos = read_demos(demo_file)
    obs, goal = demos.observations.reshape(-1, 25), demos.desired_goals.reshape(-1, 3)
    np.testing.assert_allclose(DeviceActor(policy, "cpu")(obs, goal),
                               policy.numpy_policy()(obs, goal), atol=1e-5, rtol=0)


@pytest.mark.skipif(not CUDA, reason="needs a CUDA device")
def test_eval_on_cuda_scores_the_tasks_as_on_the_cpu(tmp_path, cli):
    docs = {}
    for device in ("cpu", "cuda"):
        out = tmp_path / f"{device}.json"
        result = cli("eval", "builtin:dgail-push", "--episodes", "20", "--device", device,
                     "--json", out)
        assert result.exit_code == 0, result.output
        docs[device] = json.loads(out.read_text())
    assert docs["cuda"]["device"] == "cuda"
    assert abs(docs["cuda"]["success_rate"] - docs["cpu"]["success_rate"]) <= 0.05
