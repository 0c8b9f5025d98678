"""A policy as one ONNX graph, input pipeline included (`dgail export RUN --onnx FILE`), to run
where neither torch nor dgail is installed (onnxruntime, a robot's own runtime).

The graph takes what a gymnasium-robotics Fetch env returns, batched, and gives the action:

    inputs   observation [N, obs_dim], achieved_goal [N, goal_dim], desired_goal [N, goal_dim]
             (float32; N any batch size)
    output   action [N, action_dim] (float32, in [-max_action, max_action])

and computes exactly what dgail's own policies do (dgail.normalizer.InputPipeline, then the
actor, dgail.nets.Actor): raw values clipped at +-clip_obs, the input frame ('absolute' as the
env gives them, or 'relative': the goal as an offset from the object and the absolute gripper
and object positions zeroed), each part normalised by the trained running mean/std and clipped
at +-norm_clip std, s|g through the MLP, then tanh scaled to the action bound (or the linear
output clipped to it), and the action clipped to the bound (onnxruntime's tanh, an
approximation, can pass 1 by a float32 ulp; torch's never does). `achieved_goal` is not used
by these policies; it is an input all the same, so a caller can feed the env's observation
dict as it is.

The file's metadata_props record the task, env id, method, source checkpoint (and its SHA-256),
the input frame, the episode length and versions; docs/export.md shows how to run it.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from dgail.errors import DgailError
from dgail.normalizer import OBJECT_POS

INPUTS = ("observation", "achieved_goal", "desired_goal")
OUTPUT = "action"
OPSET = 17
"""ONNX opset of the graph (onnxruntime has run it since 1.12)."""


def require_onnx():
    """The onnx and onnxruntime modules, or a DgailError naming the extra to install."""
    try:
        import onnx
        import onnxruntime
    except ImportError as exc:
        raise DgailError(f"ONNX export needs the onnx and onnxruntime packages ({exc}): "
                         "pip install -e '.[onnx]'") from None
    return onnx, onnxruntime


class PipelinePolicy(nn.Module):
    """A PolicyCheckpoint's input pipeline and actor as torch operations, for export: the same
    arithmetic as InputPipeline.__call__ (float32) followed by the actor."""

    def __init__(self, policy):
        super().__init__()
        inputs = policy.inputs
        self.clip_obs, self.frame = float(inputs.clip_obs), inputs.frame
        self.obs_clip, self.goal_clip = float(inputs.obs_norm.clip), float(inputs.goal_norm.clip)
        for name, norm in inputs.normalizers().items():
            self.register_buffer(f"{name}_mean", torch.as_tensor(norm.mean, dtype=torch.float32))
            self.register_buffer(f"{name}_std", torch.as_tensor(norm.std, dtype=torch.float32))
        self.actor = policy.actor

    def forward(self, observation: torch.Tensor, achieved_goal: torch.Tensor,
                desired_goal: torch.Tensor) -> torch.Tensor:
        c = self.clip_obs
        obs, goal = observation.clamp(-c, c), desired_goal.clamp(-c, c)
        if self.frame == "relative":  # dgail.normalizer.to_frame
            goal = goal - obs[:, OBJECT_POS]
            obs = torch.cat([torch.zeros_like(obs[:, :OBJECT_POS.stop]),
                             obs[:, OBJECT_POS.stop:]], dim=1)
        obs = ((obs - self.obs_mean) / self.obs_std).clamp(-self.obs_clip, self.obs_clip)
        goal = ((goal - self.goal_mean) / self.goal_std).clamp(-self.goal_clip, self.goal_clip)
        action = self.actor(torch.cat([obs, goal], dim=1))
        # a no-op on torch's tanh, but onnxruntime's (an approximation) can pass 1 by an ulp
        return action.clamp(-self.actor.max_action, self.actor.max_action)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def onnx_metadata(policy, source: str | Path, norm_clip: float | None) -> dict[str, str]:
    """The metadata_props an exported graph carries (all strings, as ONNX requires)."""
    from dgail.versions import __version__
    from dgail.envs import EPISODE_STEPS

    meta = policy.meta
    props = {
        "dgail_version": __version__, "torch_version": torch.__version__,
        "task": policy.spec.task, "env_id": policy.spec.env_id,
        "method": str(meta.get("method", "policy")), "source": str(source),
        "source_checkpoint": str(policy.path), "source_sha256": _sha256(policy.path),
        "input_frame": policy.inputs.frame, "clip_obs": f"{policy.inputs.clip_obs:g}",
        "norm_clip": f"{policy.inputs.obs_norm.clip:g}",
        "max_action": f"{policy.spec.max_action:g}",
        "episode_steps": str(EPISODE_STEPS), "inputs": ",".join(INPUTS), "output": OUTPUT,
    }
    if norm_clip is not None:
        props["norm_clip_trained"] = f"{meta['normalizers']['obs']['clip']:g}"
    if meta.get("epoch") is not None:
        props["epoch"] = str(meta["epoch"])
    heldout = (meta.get("measured") or {}).get("heldout") or {}
    if "success_rate" in heldout:  # as measured by `dgail export` for the safetensors file
        props["heldout_success_rate"] = f"{heldout['success_rate']:g}"
        props["heldout_episodes"] = str(heldout.get("episodes"))
    return props


def export_onnx(source: str | Path, out: str | Path, checkpoint: str | None = None,
                norm_clip: float | None = None, force: bool = False) -> dict[str, str]:
    """Write `source`'s policy (a run directory: its `checkpoint`, best by default; a checkpoint
    file or builtin:NAME) to `out` as an ONNX graph (see the module doc), `norm_clip`, if given,
    replacing the trained input clip. The graph is checked against the torch policy on real
    observations before it is moved into place: nothing is written at `out` unless the whole
    export succeeds. Returns the metadata written."""
    from dgail.checkpoints import PolicyCheckpoint
    from dgail.export import check_norm_clip, check_target, source_policy_path

    out = check_target(out, force)
    check_norm_clip(norm_clip)
    onnx, _ = require_onnx()
    policy = PolicyCheckpoint(source_policy_path(source, checkpoint))
    if norm_clip is not None:
        policy.obs_norm.clip = policy.goal_norm.clip = float(norm_clip)
    props = onnx_metadata(policy, source, norm_clip)
    spec = policy.spec
    module = PipelinePolicy(policy).eval()
    example = (torch.zeros(2, spec.obs_dim), torch.zeros(2, spec.goal_dim),
               torch.zeros(2, spec.goal_dim))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")  # beside it: os.replace is atomic
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
            # dynamo=False: the TorchScript exporter, which needs no onnxscript
            torch.onnx.export(module, example, str(tmp), input_names=list(INPUTS),
                              output_names=[OUTPUT], opset_version=OPSET, dynamo=False,
                              dynamic_axes={name: {0: "N"} for name in (*INPUTS, OUTPUT)})
        model = onnx.load(str(tmp))
        _keep_every_input(onnx, model, spec)
        model.doc_string = (f"dgail {props['method']} policy for {spec.env_id}: "
                            f"{', '.join(INPUTS)} -> {OUTPUT}")
        onnx.helper.set_model_props(model, props)
        onnx.checker.check_model(model)
        onnx.save(model, str(tmp))
        check_against_torch(tmp, policy)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return props


def _keep_every_input(onnx, model, spec) -> None:
    """The exporter drops inputs the graph does not read (achieved_goal): put them back, in
    order, with their shapes, so the graph's signature is the env's observation dict."""
    dims = {"observation": spec.obs_dim, "achieved_goal": spec.goal_dim,
            "desired_goal": spec.goal_dim}
    present = {i.name: i for i in model.graph.input}
    wanted = [present.get(name) or onnx.helper.make_tensor_value_info(
        name, onnx.TensorProto.FLOAT, ["N", dims[name]]) for name in INPUTS]
    del model.graph.input[:]
    model.graph.input.extend(wanted)


def onnx_runtime(path: str | Path, threads: int = 1):
    """An onnxruntime InferenceSession for the graph at `path`, on the CPU, with `threads`
    intra-op threads."""
    _, ort = require_onnx()
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def onnx_actions(runtime, observation, achieved_goal, desired_goal) -> np.ndarray:
    feed = {"observation": observation, "achieved_goal": achieved_goal,
            "desired_goal": desired_goal}
    return runtime.run([OUTPUT], {k: np.asarray(v, np.float32) for k, v in feed.items()})[0]


CHECK_TOLERANCE = 1e-4


def check_against_torch(path: Path, policy, episodes: int = 4, steps: int = 10) -> float:
    """Largest |action difference| between the graph at `path` and the torch policy on real
    observations of the task (resets and random-action steps); a DgailError above
    CHECK_TOLERANCE."""
    from dgail.envs import make_env

    env = make_env(policy.spec.task)
    rng = np.random.default_rng(0)
    rows = []
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=episode)
            rows.append(obs)
            for _ in range(steps):
                obs, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape))
                rows.append(obs)
    finally:
        env.close()
    batch = {k: np.stack([r[k] for r in rows]).astype(np.float32) for k in INPUTS}
    got = onnx_actions(onnx_runtime(path), batch["observation"], batch["achieved_goal"],
                       batch["desired_goal"])
    want = policy.act(batch["observation"], batch["desired_goal"])
    worst = float(np.max(np.abs(got - want)))
    if not worst <= CHECK_TOLERANCE:
        raise DgailError(f"{path}: the exported graph's actions differ from the torch policy's "
                         f"by {worst:.3g} (> {CHECK_TOLERANCE:g}); nothing written")
    return worst
