"""`dgail export --onnx`: the graph's signature and metadata, its actions against the torch and
numpy policies on real observations (builtin policy, a clipped-output variant, a real run in
the relative frame), its held-out success against dgail's evaluation on the same tasks, the
example script run with torch and dgail unimportable, and the refusals."""

import re
import runpy
import subprocess
import sys

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path, save_checkpoint  # noqa: E402
from dgail.envs import make_env, task_seeds  # noqa: E402
from dgail.export_onnx import INPUTS, onnx_actions, onnx_runtime  # noqa: E402

from helpers import ROOT, digest, invoke  # noqa: E402

EXAMPLE = ROOT / "docs" / "examples" / "run_onnx_policy.py"
TOLERANCE = 1e-5


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    return tmp_path_factory.mktemp("onnx")


@pytest.fixture(scope="module")
def push_onnx(exports):
    out = exports / "dgail-push.onnx"
    result = invoke("export", "builtin:dgail-push", "--onnx", out)
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def observations():
    """1000 rows: 800 real FetchPush-v4 observations (resets and random-action steps), then 200
    of them spread far beyond what the env gives (up to past clip_obs), where the input clips
    and the tanh saturation act."""
    env = make_env("push")
    rng = np.random.default_rng(0)
    rows = []
    try:
        for episode in range(16):
            obs, _ = env.reset(seed=int(task_seeds("train", 7, 16)[episode]))
            for _ in range(50):
                rows.append(obs)
                obs, *_ = env.step(rng.uniform(-1, 1, 4))
    finally:
        env.close()
    batch = {k: np.stack([r[k] for r in rows]).astype(np.float32) for k in INPUTS}
    spread = {k: (v[:200] * rng.uniform(0.5, 2.0, (200, 1)) + rng.normal(0, 1, v[:200].shape)
                  * rng.choice([0.01, 0.3, 5.0, 300.0], (200, 1))).astype(np.float32)
              for k, v in batch.items()}
    return {k: np.concatenate([batch[k], spread[k]]) for k in INPUTS}


def assert_same_actions(path, policy, observations):
    runtime = onnx_runtime(path)
    got = onnx_actions(runtime, *(observations[k] for k in INPUTS))
    assert got.shape == (1000, 4) and got.dtype == np.float32
    torch_actions = policy.act(observations["observation"], observations["desired_goal"])
    numpy_actions = policy.numpy_policy()(observations["observation"],
                                          observations["desired_goal"])
    np.testing.assert_allclose(got, torch_actions, atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(got, numpy_actions, atol=TOLERANCE, rtol=0)
    one = onnx_actions(runtime, *(observations[k][:1] for k in INPUTS))  # any batch size
    np.testing.assert_allclose(one, got[:1], atol=1e-6, rtol=0)
    assert np.abs(got).max() <= policy.spec.max_action
    return got


def test_the_graph_takes_the_envs_observation_dict_and_records_its_source(push_onnx):
    model = onnx.load(str(push_onnx))
    onnx.checker.check_model(model)
    shapes = {i.name: [d.dim_param or d.dim_value for d in i.type.tensor_type.shape.dim]
              for i in model.graph.input}
    assert list(shapes) == ["observation", "achieved_goal", "desired_goal"]
    assert shapes == {"observation": ["N", 25], "achieved_goal": ["N", 3],
                      "desired_goal": ["N", 3]}
    assert all(i.type.tensor_type.elem_type == onnx.TensorProto.FLOAT for i in model.graph.input)
    assert [o.name for o in model.graph.output] == ["action"]
    meta = {p.key: p.value for p in model.metadata_props}
    source = resolve_policy_path("builtin:dgail-push")
    assert meta["task"] == "push" and meta["env_id"] == "FetchPush-v4"
    assert meta["method"] == "dgail" and meta["dgail_version"] == "0.1.0"
    assert meta["source_checkpoint"] == str(source) and meta["source_sha256"] == digest(source)
    assert meta["input_frame"] == "absolute" and meta["heldout_success_rate"] == "0.988"
    runtime = ort.InferenceSession(str(push_onnx), providers=["CPUExecutionProvider"])
    assert [i.name for i in runtime.get_inputs()] == list(INPUTS)
    assert runtime.get_modelmeta().custom_metadata_map["env_id"] == "FetchPush-v4"


def test_its_actions_are_the_torch_and_numpy_policys(push_onnx, observations):
    assert_same_actions(push_onnx, PolicyCheckpoint(resolve_policy_path("builtin:dgail-push")),
                        observations)


def test_a_clipped_output_policy_exports_its_clip(exports, observations):
    """The 'clip' actor output (a Gaussian policy's deterministic action), from the builtin
    weights with the other output recorded."""
    builtin = PolicyCheckpoint(resolve_policy_path("builtin:dgail-push"))
    meta = {k: v for k, v in builtin.meta.items() if k not in ("optimizers", "format_version")}
    meta["architecture"] = {**meta["architecture"], "actor": "mlp-relu-clip"}
    path = save_checkpoint(exports / "clip.safetensors", meta, {"actor": builtin.actor})
    out = exports / "clip.onnx"
    assert invoke("export", path, "--onnx", out).exit_code == 0
    policy = PolicyCheckpoint(path)
    assert policy.actor.output == "clip"
    got = assert_same_actions(out, policy, observations)
    assert (np.abs(got) == 1.0).any()  # the clip acted


@pytest.fixture(scope="module")
def relative_run(tmp_path_factory, demo_file):
    """A real one-epoch DGAIL run learning in the relative input frame."""
    run = tmp_path_factory.mktemp("run") / "run"
    tiny = ["--epochs", "1", "--cycles", "1", "--n-envs", "2", "--updates", "2",
            "--batch-size", "16", "--test-episodes", "2", "--buffer-episodes", "20",
            "--workers", "0", "--pretrain-steps", "5", "--input-frame", "relative"]
    result = invoke("train", "--demos", demo_file, *tiny, "--run-dir", run)
    assert result.exit_code == 0, result.output
    return run


def test_a_real_run_exports_both_files_and_its_relative_frame(relative_run, exports,
                                                              observations):
    policy_file, graph = exports / "run.safetensors", exports / "run.onnx"
    result = invoke("export", relative_run, policy_file, "--onnx", graph, "--episodes", "2")
    assert result.exit_code == 0, result.output
    policy = PolicyCheckpoint(policy_file)
    assert policy.inputs.frame == "relative"
    assert_same_actions(graph, policy, observations)
    meta = onnx_runtime(graph).get_modelmeta().custom_metadata_map
    assert meta["input_frame"] == "relative" and meta["source"] == str(relative_run)
    assert meta["source_checkpoint"] == str(relative_run / "checkpoints" / "best.safetensors")


def test_bad_sources_and_existing_targets_are_refused_and_nothing_overwritten(
        push_onnx, exports, relative_run, tmp_path):
    before = digest(push_onnx)
    result = invoke("export", "builtin:dgail-push", "--onnx", push_onnx)
    assert result.exit_code == 2 and "exists; pass --force" in result.output
    assert digest(push_onnx) == before
    unfinished = tmp_path / "unfinished"
    (unfinished / "checkpoints").mkdir(parents=True)
    (unfinished / "config.json").write_text((relative_run / "config.json").read_text())
    result = invoke("export", unfinished, "--onnx", tmp_path / "p.onnx")
    assert result.exit_code == 2 and "checkpoints/best.safetensors" in result.output
    result = invoke("export", tmp_path / "missing", "--onnx", tmp_path / "p.onnx")
    assert result.exit_code == 2 and "not found" in result.output
    assert invoke("export", "builtin:dgail-push").exit_code == 2  # nothing to write
    assert sorted(p.name for p in tmp_path.iterdir()) == ["unfinished"]
    copy = tmp_path / "copy.onnx"
    copy.write_bytes(b"mine")
    assert invoke("export", "builtin:dgail-push", "--onnx", copy).exit_code == 2
    assert copy.read_bytes() == b"mine"
    assert invoke("export", "builtin:dgail-push", "--onnx", copy, "--force").exit_code == 0
    assert digest(copy) == before  # the same graph, byte for byte
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy.onnx", "unfinished"]


@pytest.fixture(scope="module")
def onnx_heldout(push_onnx):
    """The example script's per-episode success of the graph on the first 100 held-out tasks
    of seed 0, run in this process."""
    example = runpy.run_path(str(EXAMPLE))
    first = int(task_seeds("heldout", 0, 1)[0])
    assert first == example["HELDOUT_FIRST_SEED"]
    return np.asarray(example["run"](str(push_onnx), 100, first))


@pytest.mark.slow
def test_the_graph_succeeds_where_dgails_evaluation_does(onnx_heldout):
    from dgail.evaluation import evaluate_checkpoint

    ours = evaluate_checkpoint("builtin:dgail-push", 100, seed=0, workers=0)
    first = int(task_seeds("heldout", 0, 1)[0])
    assert ours["seed_range"] == [first, first + 99]  # the tasks the script ran
    assert ours["success_rate"] == onnx_heldout.mean()
    assert ours["success_rate"] > 0.9


BLOCKER = """
import runpy, sys

class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "dgail", "cli"):
            raise ImportError(f"blocked for this test: {name}")
        return None

sys.meta_path.insert(0, Block())
for name in ("torch", "dgail"):
    try:
        __import__(name)
    except ImportError:
        pass
    else:
        raise SystemExit(f"{name} imported despite the blocker")
script, *args = sys.argv[1:]
sys.argv = [script, *args]
runpy.run_path(script, run_name="__main__")
leaked = sorted(m for m in sys.modules if m.split(".")[0] in ("torch", "dgail"))
print("imported:", leaked or "neither torch nor dgail")
"""


def test_the_example_runs_without_torch_and_dgail(push_onnx, onnx_heldout, tmp_path):
    result = subprocess.run([sys.executable, "-c", BLOCKER, str(EXAMPLE), str(push_onnx),
                             "--episodes", "20"], cwd=tmp_path, capture_output=True, text=True,
                            timeout=300, env={"PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"})
    assert result.returncode == 0, result.stderr
    match = re.search(r"success rate (\d\.\d+) \((\d+) of 20 episodes", result.stdout)
    assert match, result.stdout
    assert int(match.group(2)) == int(onnx_heldout[:20].sum())  # the same first 20 tasks
    assert "imported: neither torch nor dgail" in result.stdout
