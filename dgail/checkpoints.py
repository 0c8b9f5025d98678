"""Checkpoints: one safetensors file holding weights, with a JSON document in its header.

Layout (format_version 1), documented here where it is written:
- tensors `module/<name>/<param>`: network weights (actor, critic, targets, discriminator);
- tensors `optim/<name>/<param index>/<key>`: optimiser state (Adam moments and step);
- header metadata key `dgail`: JSON with format_version, kind ("policy" or "training"), task,
  env_id, architecture, normaliser statistics, optimiser param groups, RNG states, config,
  the command that produced it and any measured results.
Loading reads tensors and JSON only; nothing in the file is ever unpickled or executed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file

from dgail.envs import TaskSpec
from dgail.errors import DgailError
from dgail.nets import Actor
from dgail.normalizer import InputPipeline, Normalizer

FORMAT_VERSION = 1
META_KEY = "dgail"


def save_checkpoint(path: str | Path, meta: dict[str, Any],
                    modules: dict[str, torch.nn.Module] | None = None,
                    optimizers: dict[str, torch.optim.Optimizer] | None = None,
                    tensors: dict[str, torch.Tensor] | None = None) -> Path:
    """Write atomically (temp file + rename): a crash never leaves a half-written checkpoint."""
    path = Path(path)
    out: dict[str, torch.Tensor] = {}
    for name, module in (modules or {}).items():
        for key, value in module.state_dict().items():
            out[f"module/{name}/{key}"] = value.detach().cpu().contiguous().clone()
    optim_json = {}
    for name, opt in (optimizers or {}).items():
        state = opt.state_dict()
        optim_json[name] = {"param_groups": state["param_groups"], "scalars": {}}
        for idx, pstate in state["state"].items():
            for key, value in pstate.items():
                if torch.is_tensor(value):
                    out[f"optim/{name}/{idx}/{key}"] = value.detach().cpu().contiguous().clone()
                else:
                    optim_json[name]["scalars"][f"{idx}/{key}"] = value
    for key, value in (tensors or {}).items():
        out[f"extra/{key}"] = value.detach().cpu().contiguous().clone()
    doc = {"format_version": FORMAT_VERSION, **meta, "optimizers": optim_json}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    save_file(out, str(tmp), metadata={META_KEY: json.dumps(doc)})
    os.replace(tmp, path)
    return path


def read_checkpoint(path: str | Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """(tensors, JSON document) of a checkpoint, or a DgailError naming the file and problem."""
    path = Path(path)
    if not path.is_file():
        raise DgailError(f"{path}: checkpoint file not found")
    try:
        with safe_open(str(path), framework="pt") as f:
            header = f.metadata() or {}
            tensors = {key: f.get_tensor(key) for key in f.keys()}
    except (SafetensorError, OSError, ValueError) as exc:
        raise DgailError(f"{path}: not a safetensors checkpoint ({exc})") from None
    if META_KEY not in header:
        raise DgailError(f"{path}: missing the '{META_KEY}' JSON metadata in the safetensors header")
    try:
        doc = json.loads(header[META_KEY])
    except json.JSONDecodeError as exc:
        raise DgailError(f"{path}: metadata key '{META_KEY}' is not valid JSON ({exc})") from None
    if doc.get("format_version") != FORMAT_VERSION:
        raise DgailError(f"{path}: format_version {doc.get('format_version')!r}, "
                         f"expected {FORMAT_VERSION}")
    return tensors, doc


def load_module(module: torch.nn.Module, tensors: dict[str, torch.Tensor], name: str,
                path: str | Path) -> None:
    """Load `module/<name>/*` into `module`, with a one-line error on missing keys or shapes."""
    prefix = f"module/{name}/"
    state = {k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)}
    expected = module.state_dict()
    if not state:
        raise DgailError(f"{path}: no weights for '{name}' (keys '{prefix}*')")
    for key, value in expected.items():
        if key not in state:
            raise DgailError(f"{path}: missing tensor '{prefix}{key}'")
        if tuple(state[key].shape) != tuple(value.shape):
            raise DgailError(f"{path}: tensor '{prefix}{key}' has shape {tuple(state[key].shape)}, "
                             f"expected {tuple(value.shape)}")
    extra = set(state) - set(expected)
    if extra:
        raise DgailError(f"{path}: unexpected tensors for '{name}': {sorted(extra)[:3]}")
    module.load_state_dict(state)


def load_optimizer(opt: torch.optim.Optimizer, tensors: dict[str, torch.Tensor], doc: dict,
                   name: str) -> None:
    saved = doc["optimizers"][name]
    prefix = f"optim/{name}/"
    state: dict[int, dict[str, Any]] = {}
    for key, value in tensors.items():
        if key.startswith(prefix):
            idx, sub = key[len(prefix):].split("/", 1)
            state.setdefault(int(idx), {})[sub] = value
    for key, value in saved["scalars"].items():
        idx, sub = key.split("/", 1)
        state.setdefault(int(idx), {})[sub] = value
    opt.load_state_dict({"state": state, "param_groups": saved["param_groups"]})


BUILTIN_DIR = Path(__file__).parent / "builtin"


def builtin_policy(name: str) -> Path:
    """Path of a policy shipped in the package, e.g. 'expert-push' or 'dgail-push'."""
    path = BUILTIN_DIR / f"{name}.safetensors"
    if not path.is_file():
        shipped = sorted(p.stem for p in BUILTIN_DIR.glob("*.safetensors"))
        raise DgailError(f"no builtin policy {name!r}; shipped: {', '.join(shipped) or 'none'}")
    return path


def builtin_expert_path(task: str) -> Path:
    """The shipped DDPG+HER expert for `task` (dgail/builtin/expert-<task>.safetensors)."""
    from dgail.envs import env_id

    env_id(task)  # an unknown task is refused by name
    return builtin_policy(f"expert-{task}")


def load_expert(task: str, expert: str = "builtin") -> "PolicyCheckpoint":
    """The builtin expert for `task`, or a checkpoint/run directory at path `expert`."""
    if expert == "builtin":
        return PolicyCheckpoint(builtin_expert_path(task), task)
    return PolicyCheckpoint(resolve_policy_path(expert), task)


RUN_CHECKPOINTS = ("best", "last")


def resolve_policy_path(spec: str | Path, checkpoint: str | None = None) -> Path:
    """'builtin:NAME', a checkpoint file, or a run directory: its `checkpoint` ('best' by
    monitor success, 'last' where training ended, or 'epoch-N' / 'N', the snapshot of metrics
    row N), by default best, else last."""
    if checkpoint is not None and checkpoint not in RUN_CHECKPOINTS:
        number = checkpoint.removeprefix("epoch-")
        if not number.isdigit():
            raise DgailError(f"--checkpoint must be best, last or epoch-N, not {checkpoint!r}")
        checkpoint = f"epoch-{int(number):04d}"
    text = str(spec)
    path = Path(text)
    if path.is_dir():
        names = (checkpoint,) if checkpoint else RUN_CHECKPOINTS
        for name in names:
            if (path / "checkpoints" / f"{name}.safetensors").is_file():
                return path / "checkpoints" / f"{name}.safetensors"
        snapshots = sorted(p.stem for p in (path / "checkpoints").glob("epoch-*.safetensors"))
        raise DgailError(f"{path}: a directory without "
                         f"{' or '.join(f'checkpoints/{n}.safetensors' for n in names)}"
                         + (f" (snapshots: {', '.join(snapshots)})" if snapshots else ""))
    if checkpoint is not None:
        raise DgailError(f"--checkpoint selects a run directory's checkpoint; {spec} is not "
                         "a directory")
    if text.startswith("builtin:"):
        return builtin_policy(text.split(":", 1)[1])
    return path


class PolicyCheckpoint:
    """A deterministic actor with its normalisers, rebuilt from any checkpoint's JSON + weights."""

    def __init__(self, path: str | Path, task: str | None = None):
        self.path = Path(path)
        tensors, self.meta = read_checkpoint(self.path)
        if task is not None and self.meta.get("task") != task:
            raise DgailError(f"{self.path}: checkpoint is for task {self.meta.get('task')!r}, "
                             f"not {task!r}")
        try:
            arch = self.meta["architecture"]
            output = {"mlp-relu-tanh": "tanh", "mlp-relu-clip": "clip"}[arch["actor"]]
            self.spec = TaskSpec(**self.meta["spec"])
            self.inputs = InputPipeline(
                Normalizer.from_state_dict(self.meta["normalizers"]["obs"]),
                Normalizer.from_state_dict(self.meta["normalizers"]["goal"]),
                float(self.meta["clip_obs"]), self.meta.get("input_frame", "absolute"))
            hidden = tuple(arch["hidden"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DgailError(f"{self.path}: metadata is missing or has a bad field ({exc})") from None
        self.obs_norm, self.goal_norm = self.inputs.obs_norm, self.inputs.goal_norm
        if self.obs_norm.size != self.spec.obs_dim or self.goal_norm.size != self.spec.goal_dim:
            raise DgailError(f"{self.path}: normaliser sizes do not match the task's shapes")
        self.actor = Actor(self.spec.input_dim, self.spec.action_dim, self.spec.max_action, hidden,
                           output)
        load_module(self.actor, tensors, "actor", self.path)
        self.actor.eval()

    @property
    def epoch(self) -> int | None:
        """Epochs of training behind this checkpoint (its metadata's 'epoch'), if recorded."""
        epoch = self.meta.get("epoch")
        return int(epoch) if isinstance(epoch, (int, float)) else None

    @torch.no_grad()
    def act(self, obs, goal):
        return self.actor(torch.as_tensor(self.inputs(obs, goal))).numpy()

    __call__ = act

    def numpy_policy(self, n: int = 0, steps: int = 0):
        from dgail.numpy_policy import NumpyActor

        return NumpyActor(self.actor, self.inputs)

    def on_device(self, device: str):
        """This policy for rollouts computing on torch `device` (a resolved name,
        dgail.device.resolve_device): itself on the CPU (run as its numpy copy inside the env
        workers), else a DeviceActor."""
        return self if device == "cpu" else DeviceActor(self, device)


class DeviceActor:
    """A checkpoint's actor on a torch device (a GPU), called once per step for every env of a
    rollout; the input pipeline stays on the CPU (numpy, as everywhere)."""

    def __init__(self, policy: PolicyCheckpoint, device: str):
        import copy

        self.inputs, self.device = policy.inputs, torch.device(device)
        self.actor = copy.deepcopy(policy.actor).to(self.device).eval()

    @torch.no_grad()
    def __call__(self, obs, goal):
        x = torch.as_tensor(self.inputs(obs, goal), device=self.device)
        return self.actor(x).float().cpu().numpy()


def policy_meta(agent, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON part every checkpoint with an actor carries, so eval can rebuild the policy."""
    from dataclasses import asdict

    return {
        "task": agent.spec.task,
        "env_id": agent.spec.env_id,
        "spec": asdict(agent.spec),
        "architecture": {"actor": f"mlp-relu-{agent.actor_output}",
                         "hidden": list(agent.config.hidden)},
        "clip_obs": agent.config.clip_obs,
        "input_frame": agent.inputs.frame,
        "normalizers": {name: n.state_dict() for name, n in agent.normalizers().items()},
        **(extra or {}),
    }
