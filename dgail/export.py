"""Standalone policy files: a run's actor and input normalisers, its held-out success measured and
recorded in the file (how the builtin policies are made; `dgail export`)."""

from __future__ import annotations

import os
from pathlib import Path

from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path, save_checkpoint
from dgail.errors import DgailError

TRAINING_ONLY = ("optimizers", "format_version", "rng", "extra", "replay_total")
"""Checkpoint metadata a policy file does not carry."""


def check_target(out: str | Path, force: bool) -> Path:
    """`out` as a Path, or a DgailError if it exists (without `force`) or is a directory."""
    out = Path(out)
    if out.is_dir():
        raise DgailError(f"{out}: is a directory; give the file's path")
    if out.exists() and not force:
        raise DgailError(f"{out}: exists; pass --force to overwrite")
    return out


def check_norm_clip(norm_clip: float | None) -> None:
    if norm_clip is not None and not norm_clip > 0:
        raise DgailError(f"--norm-clip must be positive, not {norm_clip}")


def source_policy_path(source: str | Path, checkpoint: str | None = None) -> Path:
    """The checkpoint an export reads: of a run directory its `checkpoint` (best by default),
    else `source` itself (a checkpoint file or builtin:NAME)."""
    if Path(source).is_dir():
        from dgail.runs import RunDir

        RunDir.open(source)
        return resolve_policy_path(source, checkpoint or "best")
    return resolve_policy_path(source, checkpoint)


def export_policy(source: str | Path, out: str | Path, episodes: int = 1000,
                  checkpoint: str | None = None, norm_clip: float | None = None,
                  force: bool = False) -> dict:
    """Write `source`'s policy (a run directory: its `checkpoint`, best by default; or a
    checkpoint file) to `out`, measured on `episodes` held-out tasks as written (with
    `norm_clip`, if given, replacing the trained input clip). Returns the measured result.
    Nothing is written at `out` unless the whole export succeeds."""
    from dgail.evaluation import evaluate_checkpoint

    source, out = Path(source), check_target(out, force)
    check_norm_clip(norm_clip)
    path = source_policy_path(source, checkpoint)
    policy = PolicyCheckpoint(path)
    meta = {k: v for k, v in policy.meta.items() if k not in TRAINING_ONLY}
    meta.update(kind="policy", source_run=str(source), source_checkpoint=str(path))
    if norm_clip is not None:
        trained = {name: meta["normalizers"][name]["clip"] for name in ("obs", "goal")}
        for name in ("obs", "goal"):
            meta["normalizers"][name] = {**meta["normalizers"][name], "clip": norm_clip}
        meta["norm_clip_changed"] = {"trained": trained, "exported": norm_clip}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    save_checkpoint(tmp, meta, {"actor": policy.actor})
    try:  # measured as written (with its clip), then moved into place
        result = evaluate_checkpoint(str(tmp), episodes, task=policy.spec.task)
        result["policy"] = str(out)
        result["method"] = policy.meta.get("method", "policy")
        meta["measured"] = {**meta.get("measured", {}), "heldout": result}
        save_checkpoint(tmp, meta, {"actor": policy.actor})
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return result
