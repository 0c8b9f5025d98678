"""Run directories: config.json, metrics.csv, TensorBoard events, checkpoints, persisted replay.

    runs/<method>/<task>/<stamp>-s<seed>/
        config.json          the full config and the command line
        metrics.csv          one row per completed epoch
        tb/                  TensorBoard events (namespaced keys: train/..., eval/...)
        checkpoints/last.safetensors   state after the last completed epoch (for --resume)
        checkpoints/best.safetensors   policy of the best monitored epoch
        checkpoints/epoch-<e>.safetensors  policy after metrics row e (with --snapshot-every)
        replay/epoch_<e>.npz the episodes collected in epoch e (so a resumed run has its buffer)

Resume contract: everything after the last checkpoint is discarded (metrics rows beyond it are
dropped, TensorBoard purges later steps), so a killed run continues with no lost or duplicated
epoch.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from dgail.errors import DgailError


def new_run_dir(root: str | Path, method: str, task: str, seed: int) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = Path(root) / method / task / f"{stamp}-s{seed}"
    n = 1
    while path.exists():
        path = Path(root) / method / task / f"{stamp}-{n}-s{seed}"
        n += 1
    return path


def fork_run(source: str | Path, dest: str | Path, changes: dict[str, Any], epoch: int,
             command: str | None = None) -> "RunDir":
    """Copy run `source` (last checkpoint, best policy, metrics, persisted replay) to `dest` with
    config fields changed (`changes`: dotted path -> new value), to continue it differently.
    The new config.json names the source, the epoch it was forked at (that of its last
    checkpoint) and the changes; the source is left untouched. `dest` must not hold a run."""
    src = RunDir.open(source)
    dst = RunDir(dest)
    if dst.path.exists() and any(dst.path.iterdir()):
        raise DgailError(f"{dst.path}: exists and is not empty; choose a new directory")
    config = src.config()
    for dotted, value in changes.items():
        node = config
        *parents, leaf = dotted.split(".")
        for key in parents:
            node = node.get(key) if isinstance(node, dict) else None
        if not isinstance(node, dict):  # a field may be new (older configs lack it), not its parent
            raise DgailError(f"{src.config_path}: has no field '{dotted}' to change")
        node[leaf] = value
    config["forked_from"] = {"run": str(src.path), "epoch": epoch,
                             "changes": dict(changes), "command": config.get("command")}
    config["command"] = command or " ".join(sys.argv)
    tmp = dst.path.with_name(dst.path.name + ".forking")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    shutil.copytree(src.ckpt_dir, tmp / "checkpoints")
    if src.replay_dir.is_dir():
        shutil.copytree(src.replay_dir, tmp / "replay")
    if src.metrics_path.is_file():
        shutil.copy2(src.metrics_path, tmp / "metrics.csv")
    write_json(tmp / "config.json", config)
    if dst.path.exists():
        dst.path.rmdir()
    os.replace(tmp, dst.path)
    return dst


def write_json(path: Path, doc: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, sort_keys=False, default=str) + "\n")
    os.replace(tmp, path)


def read_json(path: Path) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise DgailError(f"{path}: file not found") from None
    except json.JSONDecodeError as exc:
        raise DgailError(f"{path}: not valid JSON ({exc})") from None


class RunDir:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.config_path = self.path / "config.json"
        self.metrics_path = self.path / "metrics.csv"
        self.ckpt_dir = self.path / "checkpoints"
        self.last_ckpt = self.ckpt_dir / "last.safetensors"
        self.best_ckpt = self.ckpt_dir / "best.safetensors"
        self.replay_dir = self.path / "replay"
        self._tb = None

    @classmethod
    def create(cls, path: str | Path, config: dict, command: str | None = None) -> "RunDir":
        run = cls(path)
        if run.config_path.exists():
            raise DgailError(f"{run.path}: already holds a run; use --resume {run.path} to continue "
                             f"it or choose another --out")
        run.path.mkdir(parents=True, exist_ok=True)
        run.ckpt_dir.mkdir(exist_ok=True)
        run.replay_dir.mkdir(exist_ok=True)
        write_json(run.config_path, {**config, "command": command or " ".join(sys.argv)})
        return run

    @classmethod
    def open(cls, path: str | Path) -> "RunDir":
        run = cls(path)
        if not run.config_path.is_file():
            raise DgailError(f"{run.path}: not a run directory (no config.json)")
        return run

    def config(self) -> dict:
        return read_json(self.config_path)

    def snapshot_ckpt(self, epoch: int) -> Path:
        """The policy snapshot of metrics row `epoch` (LoopConfig.snapshot_every)."""
        return self.ckpt_dir / f"epoch-{epoch:04d}.safetensors"

    # ---------------------------------------------------------------- metrics
    def metrics(self) -> list[dict[str, str]]:
        if not self.metrics_path.exists():
            return []
        with self.metrics_path.open(newline="") as f:
            return list(csv.DictReader(f))

    def truncate_metrics(self, epochs_done: int) -> None:
        """Keep only rows of epochs < epochs_done (rows written after the last checkpoint go)."""
        rows = [r for r in self.metrics() if int(r["epoch"]) < epochs_done]
        self._write_rows(rows, list(rows[0].keys()) if rows else None)

    def _write_rows(self, rows, fields):
        tmp = self.metrics_path.with_name("metrics.csv.tmp")
        with tmp.open("w", newline="") as f:
            if fields:
                writer = csv.DictWriter(f, fieldnames=fields)
                writer.writeheader()
                writer.writerows(rows)
        os.replace(tmp, self.metrics_path)

    def append_metrics(self, row: dict[str, Any]) -> None:
        rows = self.metrics()
        fields = list(rows[0].keys()) if rows else []
        for key in row:
            if key not in fields:
                fields.append(key)
        rows.append({k: _fmt(v) for k, v in row.items()})
        self._write_rows(rows, fields)
        tb = self.tensorboard()
        if tb is not None:
            for key, value in row.items():
                if key != "epoch" and isinstance(value, (int, float)) and np.isfinite(value):
                    tb.add_scalar(key, value, int(row["epoch"]))
            tb.flush()

    def tensorboard(self, purge_step: int | None = None):
        if self._tb is None:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:  # tensorboard is a dependency, but stay usable without it
                return None
            self._tb = SummaryWriter(str(self.path / "tb"), purge_step=purge_step)
        return self._tb

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None

    # ---------------------------------------------------------------- replay persistence
    def save_replay_chunk(self, epoch: int, episodes: dict[str, np.ndarray]) -> None:
        path = self.replay_dir / f"epoch_{epoch:05d}.npz"
        tmp = self.replay_dir / f"epoch_{epoch:05d}.tmp.npz"
        np.savez(tmp, **episodes)
        os.replace(tmp, path)

    def load_replay_chunks(self, epochs_done: int, keep_last: int) -> list[dict[str, np.ndarray]]:
        """Chunks of epochs < epochs_done, oldest first, enough to hold `keep_last` episodes."""
        paths = sorted(p for p in self.replay_dir.glob("epoch_*.npz")
                       if ".tmp" not in p.name and int(p.stem.split("_")[1]) < epochs_done)
        chunks, total = [], 0
        for path in reversed(paths):
            try:
                with np.load(path, allow_pickle=False) as data:
                    chunk = {k: data[k] for k in data.files}
            except (ValueError, OSError, KeyError, EOFError) as exc:
                raise DgailError(f"{path}: not a replay chunk of plain arrays ({exc}); "
                                 f"nothing was loaded from it") from None
            if "action" not in chunk:
                raise DgailError(f"{path}: replay chunk without 'action'")
            chunks.append(chunk)
            total += len(chunk["action"])
            if total >= keep_last:
                break
        return list(reversed(chunks))

    def prune_replay_chunks(self, epochs_done: int, keep_last: int) -> None:
        """Delete chunks older than what a resume would need."""
        paths = sorted(p for p in self.replay_dir.glob("epoch_*.npz") if ".tmp" not in p.name)
        total = 0
        for path in reversed(paths):
            if int(path.stem.split("_")[1]) >= epochs_done:
                continue
            if total >= keep_last:
                path.unlink()
                continue
            with np.load(path, allow_pickle=False) as data:
                total += len(data["action"])


def _fmt(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    return value


def rng_state(rng: np.random.Generator) -> dict:
    return rng.bit_generator.state


def restore_rng(state: dict) -> np.random.Generator:
    bitgen = getattr(np.random, state["bit_generator"])()
    bitgen.state = state
    return np.random.Generator(bitgen)
