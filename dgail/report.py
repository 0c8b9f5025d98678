"""Figures and tables from run directories (metrics.csv), with matplotlib."""

from __future__ import annotations

import csv
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dgail.errors import DgailError
from dgail.evaluation import ewma_series
from dgail.runs import RunDir


@dataclass
class Curve:
    label: str
    run: Path
    epochs: np.ndarray
    episodes: np.ndarray
    wall_s: np.ndarray
    success: np.ndarray
    demo_success: float | None

    def ewma(self, beta: float = 0.9) -> np.ndarray:
        return ewma_series(self.success, beta)

    def first_epoch_at(self, level: float = 0.95, beta: float = 0.9) -> int | None:
        """First epoch (1-based count of epochs done) whose EWMA success reaches `level`."""
        return self._first(self.ewma(beta) >= level)

    def first_raw_epoch_at(self, level: float = 0.95) -> int | None:
        """First epoch (1-based) whose own success (not smoothed) reaches `level`."""
        return self._first(self.success >= level)

    def tail_mean(self, n: int = 10) -> float:
        """Mean success over the last `n` epochs (all of them if fewer)."""
        return float(self.success[-n:].mean())

    def _first(self, hits: np.ndarray) -> int | None:
        idx = np.flatnonzero(hits)
        return int(self.epochs[idx[0]]) + 1 if len(idx) else None


def load_curve(path: str | Path, label: str | None = None) -> Curve:
    run = RunDir.open(path)
    rows = run.metrics()
    if not rows:
        raise DgailError(f"{run.metrics_path}: no completed epochs")
    for key in ("epoch", "episodes", "eval/success_rate", "time/wall_s"):
        if key not in rows[0]:
            raise DgailError(f"{run.metrics_path}: missing column '{key}'")
    demo = rows[0].get("demo/success_rate")
    return Curve(
        label=label or run.path.name, run=run.path,
        epochs=np.array([int(r["epoch"]) for r in rows]),
        episodes=np.array([int(r["episodes"]) for r in rows]),
        wall_s=np.array([float(r["time/wall_s"]) for r in rows]),
        success=np.array([float(r["eval/success_rate"]) for r in rows]),
        demo_success=float(demo) if demo not in (None, "") else None)


def plot_success(curves: list[Curve], out: str | Path, title: str = "", x: str = "epoch",
                 beta: float = 0.9) -> Path:
    """Success per epoch (thin) and its EWMA (thick) per run; demo success rate dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, curve in enumerate(curves):
        color = f"C{i % 10}"
        xs = {"epoch": curve.epochs + 1, "episodes": curve.episodes,
              "minutes": curve.wall_s / 60}[x]
        ax.plot(xs, curve.success, color=color, alpha=0.3, linewidth=1)
        ax.plot(xs, curve.ewma(beta), color=color, linewidth=2, label=curve.label)
    demo = [c.demo_success for c in curves if c.demo_success is not None]
    if demo:
        ax.axhline(demo[0], color="green", linestyle="--", linewidth=1,
                   label=f"demonstrations ({100 * demo[0]:.1f} %)")
    ax.axhline(0.95, color="grey", linestyle=":", linewidth=1)
    ax.set_xlabel({"epoch": "epoch", "episodes": "training episodes",
                   "minutes": "wall-clock minutes"}[x])
    ax.set_ylabel("success rate")
    ax.text(0.01, 0.02, f"thin: per epoch, thick: EWMA (beta = {beta})", transform=ax.transAxes,
            fontsize=7, va="bottom", color="dimgrey")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    place_legend(ax, fig)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def milestone_table(curves: list[Curve], level: float = 0.95) -> str:
    """Markdown: per run, epochs done, the first epoch whose success (per epoch and EWMA) reaches
    `level`, final success and EWMA, the mean of the last 10 epochs and the wall time."""
    pct = f"{100 * level:g} %"
    lines = [f"| run | epochs | first epoch >= {pct} | epoch EWMA >= {pct} | final success | "
             "final EWMA | mean of last 10 | wall (min) |",
             "|---|---|---|---|---|---|---|---|"]
    for c in curves:
        raw, hit = c.first_raw_epoch_at(level), c.first_epoch_at(level)
        lines.append(f"| {c.label} | {len(c.epochs)} | {raw if raw else 'not reached'} | "
                     f"{hit if hit else 'not reached'} | {c.success[-1]:.2f} | "
                     f"{c.ewma()[-1]:.3f} | {c.tail_mean():.3f} | {c.wall_s[-1] / 60:.1f} |")
    return "\n".join(lines) + "\n"


def write_csv(curves: list[Curve], out: str | Path) -> None:
    with open(out, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run", "epoch", "episodes", "wall_s", "success", "success_ewma"])
        for c in curves:
            for row in zip(c.epochs, c.episodes, c.wall_s, c.success, c.ewma()):
                writer.writerow([c.label, *row])


# ------------------------------------------------------------------ many runs (sweeps)
@dataclass
class RunInfo:
    path: Path
    method: str
    task: str
    seed: int
    zeta2: float | None
    zeta3: float | None
    num_demos: int | None = None
    """The run's --num-demos (None: all the file's episodes, or a method without demos)."""
    input_frame: str = "absolute"
    preset: str | None = None
    """The run's `dgail train --preset` ('paper k=2': with its k, episodes per epoch / 100)."""
    variant: str = ""
    """The options that set this run apart from others of the same label (find_runs)."""
    at_defaults: bool = False
    """Trained exactly as `dgail train --method M --num-demos N` would train it in this version (the
    method's defaults for N, few-demonstration defaults included; seed and epochs aside)."""
    options: dict = field(default_factory=dict, repr=False, compare=False)
    """The run's training options (config.json flattened, bookkeeping left out)."""

    @property
    def label(self) -> str:
        """The method, marked when its networks saw relative inputs (--input-frame relative),
        when its reward is D's log-odds (--reward-form logit, logit-std), when its
        demonstrations were turned (--demo-rotate) and with the preset its config was built
        from."""
        text = self.method + (" relative" if self.input_frame == "relative" else "")
        form = self.options.get("disc.reward_form")
        if form in LOG_ODDS_LABELS:
            text += f" {LOG_ODDS_LABELS[form]}"
        turn = self.options.get("demo_rotate", "none")
        if turn != "none":
            text += f" turned-{turn}"
        return f"{text} {self.preset}" if self.preset else text

    @property
    def setting(self) -> str:
        """What a run's seeds share: the label, zetas and number of demonstrations."""
        text = self.label if self.zeta2 is None else \
            f"{self.label} z2={self.zeta2:g} z3={self.zeta3:g}"
        text = text if self.num_demos is None else f"{text} n={self.num_demos}"
        return f"{text} {self.variant}" if self.variant else text


LOG_ODDS_LABELS = {"logit": "log-odds", "logit-std": "log-odds-std"}
"""Label marks of the rewards from D's log-odds (dgail's default below 1000 demonstrations)."""

# config.json entries that do not change what a run learns (or only its float rounding), left
# out when runs are told apart
BOOKKEEPING = {"loop.seed", "loop.epochs", "loop.workers", "loop.snapshot_every", "loop.device",
               "loop.test_episodes", "loop.ddpg.compile_updates", "command"}


def _options(cfg: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in cfg.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_options(value, f"{name}."))
        elif name == "demos":  # the file, wherever it lies
            out[name] = Path(value).name if value else value
        elif name not in BOOKKEEPING:
            out[name] = tuple(value) if isinstance(value, list) else value
    return out


def _filled(cfg: dict, cls) -> dict:
    """config.json as `cls` reads it: a field it lacks (written before the field existed) at
    its dataclass default, the behaviour from before the option."""
    from dgail.configs import from_dict, to_dict

    return to_dict(from_dict(cls, cfg))


def _filled_options(cfg: dict, method: str) -> dict:
    """The run's options with the fields its config.json lacks filled (_filled); a config no
    method reads is taken as it is."""
    from dgail.methods import METHOD_NAMES, get_method

    if method not in METHOD_NAMES:
        return _options(cfg)
    try:
        full = _filled(cfg, type(get_method(method).default_config()))
    except DgailError:
        return _options(cfg)
    return _options({**cfg, **full})


def _mark_variants(infos: list[RunInfo]) -> None:
    """Runs that share task and setting but differ in other options (e.g. --demo-relabel, a
    discriminator learning rate) are different settings, not seeds of one: each gets, as
    'name=value' in its setting, the options where it departs from the value most of them share.
    A field a run's config.json lacks counts at its default (_filled_options); an option still
    missing from some run's options (a config no method reads) is not compared."""
    groups: dict[tuple, list[RunInfo]] = {}
    for info in infos:
        groups.setdefault((info.task, info.setting), []).append(info)
    for runs in groups.values():
        keys = set.intersection(*(set(r.options) for r in runs))
        common = {}
        for k in sorted(keys):
            counts = Counter(repr(r.options[k]) for r in runs)
            if len(counts) > 1:
                common[k] = min(counts, key=lambda v: (-counts[v], v))
        for r in runs:
            r.variant = " ".join(f"{_short(k)}={_value(r.options[k])}"
                                 for k, v in common.items() if repr(r.options[k]) != v)


def _short(key: str) -> str:
    return key.removeprefix("loop.ddpg.").removeprefix("loop.")


def _value(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, tuple):
        return "-".join(_value(x) for x in v)
    return str(v)


def _preset_label(cfg: dict) -> str | None:
    """'paper k=<episodes per epoch / 100>' for a run built with --preset paper ('paper-plus
    k=...' with --preset paper-plus), else the preset's name (None without one)."""
    preset = cfg["loop"].get("preset")
    if preset not in ("paper", "paper-plus"):
        return preset
    loop = cfg["loop"]
    per_cycle = loop["n_envs"] * cfg.get("rollouts_per_cycle", 1) * cfg.get("n_steps", 50) // 50
    return f"{preset} k={per_cycle * loop['cycles_per_epoch'] / 100:g}"


def at_method_defaults(cfg: dict) -> bool:
    """Whether a run's config.json is its method's `dgail train` config for its task and number
    of demonstrations (dgail.methods.build_config with no options), apart from bookkeeping
    (seed, epochs, workers, ...) and PER_MACHINE. A field missing from the run's
    config (written before the field existed) counts at its dataclass default, the behaviour
    from before the option. A run built with a preset is not at the defaults."""
    from dgail.configs import to_dict
    from dgail.methods import METHOD_NAMES, build_config

    method, n = cfg.get("method"), cfg.get("num_demos")
    if method not in METHOD_NAMES or cfg["loop"].get("preset"):
        return False
    try:
        default = build_config(method, cfg["loop"]["task"], {"num_demos": n},
                               demos=cfg.get("demos"), n_demos=n)
    except DgailError:
        return False
    ours = _options({"method": method, **_filled(cfg, type(default))})
    theirs = _options({"method": method, **to_dict(default)})
    return all(ours[k] == theirs[k] for k in theirs if k not in PER_MACHINE)


PER_MACHINE = {"demos", "loop.ddpg.matmul_dtype"}
"""Options left out when a run is compared with its method's defaults: where the demonstration
file lies, and the float format of the updates' products (`dgail train` picks bfloat16 on CPUs
with bf16 matrix units)."""


def find_runs(paths: list[str | Path]) -> list[RunInfo]:
    """Run directories given directly or found (by their metrics.csv) under the given roots."""
    found: list[Path] = []
    for p in map(Path, paths):
        if (p / "config.json").is_file():
            found.append(p)
        elif p.is_dir():
            found += sorted(m.parent for m in p.rglob("metrics.csv")
                            if (m.parent / "config.json").is_file())
        else:
            raise DgailError(f"{p}: neither a run directory nor a directory of runs")
    if not found:
        raise DgailError(f"no run directories (with config.json and metrics.csv) in "
                         f"{', '.join(map(str, paths))}")
    infos = []
    for path in dict.fromkeys(found):
        cfg = RunDir.open(path).config()
        method = cfg.get("method") or path.parent.parent.name  # runs/<method>/<task>/<run>
        frame = cfg["loop"].get("ddpg", {}).get("input_frame", "absolute")
        infos.append(RunInfo(path, method, cfg["loop"]["task"], int(cfg["loop"]["seed"]),
                             cfg.get("zeta2"), cfg.get("zeta3"), cfg.get("num_demos"), frame,
                             _preset_label(cfg), at_defaults=at_method_defaults(cfg),
                             options=_filled_options(cfg, method)))
    _mark_variants(infos)
    return infos


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_methods(groups: dict[str, list[Curve]], out: Path, title: str, beta: float = 0.9):
    """Fig. 4: per method (or setting) the EWMA success averaged over its seeds, the seeds' range
    shaded; the demonstrations' success rate dashed."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    demo = None
    for i, (label, curves) in enumerate(sorted(groups.items())):
        n = min(len(c.epochs) for c in curves)
        ew = np.stack([c.ewma(beta)[:n] for c in curves])
        xs = np.arange(1, n + 1)
        ax.plot(xs, ew.mean(0), color=f"C{i % 10}", linewidth=2,
                label=f"{label} ({len(curves)} seed{'s' * (len(curves) > 1)})")
        if len(curves) > 1:
            ax.fill_between(xs, ew.min(0), ew.max(0), color=f"C{i % 10}", alpha=0.15)
        demo = demo or next((c.demo_success for c in curves if c.demo_success is not None), None)
    if demo is not None:
        ax.axhline(demo, color="green", linestyle="--", linewidth=1,
                   label=f"demonstrations ({100 * demo:.1f} %)")
    _finish(ax, fig, out, title, f"EWMA (beta = {beta}) success; band: min-max over seeds")
    return out


LEGEND_INSIDE = 12
"""Legend entries that fit inside the axes; a figure with more puts them below, in columns."""
LEGEND_INSIDE_CHARS = 240
"""Characters of legend text (entries x the longest label) that fit inside the axes: settings
told apart by their options have long labels, and a few of them would cover the curves."""
LEGEND_ONE_COLUMN = 50
"""Labels longer than this many characters go below the axes one per line."""


def place_legend(ax, fig) -> int:
    """Inside the axes for up to LEGEND_INSIDE entries of short labels (returns 0); below them
    otherwise, in one column for long labels, else two or three, the figure growing by the
    legend's height so the axes keep their size (returns the number of columns)."""
    labels = ax.get_legend_handles_labels()[1]
    n, longest = len(labels), max(map(len, labels), default=0)
    if n <= LEGEND_INSIDE and n * longest <= LEGEND_INSIDE_CHARS:
        ax.legend(loc="best", fontsize=8)
        return 0
    ncol = 1 if longest > LEGEND_ONE_COLUMN else 2 if n <= 40 else 3
    width, height = fig.get_size_inches()
    fig.set_size_inches(width * (1.4 if ncol == 3 else 1), height + 0.13 * -(-n // ncol) + 0.4)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=ncol, fontsize=6,
              frameon=False)
    return ncol


def _finish(ax, fig, out: Path, title: str, note: str, xlabel: str = "epoch",
            ylabel: str = "success rate", note_top: bool = False):
    plt = _pyplot()
    ax.axhline(0.95, color="grey", linestyle=":", linewidth=1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3, which="both")
    place_legend(ax, fig)
    ax.text(0.01, 0.98 if note_top else 0.02, note, transform=ax.transAxes, fontsize=7,
            va="top" if note_top else "bottom", color="dimgrey")
    ax.set_title(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def plot_seeds(curves: list[Curve], out: Path, title: str, beta: float = 0.9):
    """Figs. 6-7: one EWMA line per seed."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, c in enumerate(curves):
        ax.plot(c.epochs + 1, c.ewma(beta), color=f"C{i % 10}", linewidth=1.5, label=c.label)
    _finish(ax, fig, out, title, f"EWMA (beta = {beta}) success, one line per seed")
    return out


def plot_trajectories(evals: list[dict], out: Path, title: str, n: int = 3):
    """Fig. 5: 3-D end-effector paths of the demonstration and the policy on the same tasks."""
    plt = _pyplot()
    fig = plt.figure(figsize=(6, 5), dpi=120)
    ax = fig.add_subplot(projection="3d")
    trajs = [t for e in evals for t in e.get("trajectories", [])][:n]
    for i, t in enumerate(trajs):
        demo, pol = np.array(t["demo_eef"]), np.array(t["policy_eef"])
        color = f"C{i % 10}"
        ax.plot(*demo.T, color=color, linestyle="--", linewidth=1.5,
                label="expert" if i == 0 else None)
        ax.plot(*pol.T, color=color, linewidth=1.5, label="policy" if i == 0 else None)
        ax.scatter(*np.array(t["goal"]), color=color, marker="*", s=80,
                   label="goal" if i == 0 else None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def read_imitation_evals(run: Path) -> list[dict]:
    """The run's `dgail eval --mse` results, the newest per checkpoint (best / last / ...) and
    demonstration file: after a run is resumed and evaluated again, its older 'last' result
    describes a checkpoint that no longer exists and would otherwise be averaged in."""
    import json

    def age(item: tuple[Path, dict]) -> tuple[int, float, str]:
        path, ev = item
        epoch = ev.get("checkpoint_epoch")
        return (-1 if epoch is None else epoch, path.stat().st_mtime, path.name)

    found = [(p, json.loads(p.read_text())) for p in (run / "eval").glob("mse-*.json")]
    newest = {(checkpoint_name(ev), str(ev.get("demos"))): ev for _, ev in sorted(found, key=age)}
    return list(newest.values())


def checkpoint_name(ev: dict) -> str:
    """'best' or 'last' for a run's checkpoint, else the policy file's name."""
    return Path(ev["policy"]).stem


def _epochs(evs: list[dict]) -> str:
    found = sorted({e["checkpoint_epoch"] for e in evs if e.get("checkpoint_epoch") is not None})
    return ", ".join(map(str, found)) if found else "?"


def imitation_table(rows: list[tuple[RunInfo, dict]]) -> tuple[str, list[list]]:
    """Tables 1-2: per task and setting, MSE (cm^2), completion time and success, mean over
    the runs (seeds) evaluated."""
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for info, ev in rows:
        groups.setdefault((info.task, info.setting, checkpoint_name(ev)), []).append(ev)
    lines = ["| task | setting | checkpoint | epochs trained | runs | trajectory MSE (cm²) | "
             "median task MSE (cm²) | completion time (steps) | success |",
             "|---|---|---|---|---|---|---|---|---|"]
    table = [["task", "setting", "checkpoint", "epochs_trained", "runs", "mse_cm2",
              "mse_cm2_median", "completion_time", "success_rate"]]
    for (task, setting, ckpt), evs in sorted(groups.items()):
        mse = float(np.mean([e["mse_cm2"] for e in evs]))
        median = float(np.mean([e.get("mse_cm2_median", np.nan) for e in evs]))
        ct = float(np.mean([e["completion_time"] for e in evs]))
        sr = float(np.mean([e["success_rate"] for e in evs]))
        epochs = _epochs(evs)
        lines.append(f"| {task} | {setting} | {ckpt} | {epochs} | {len(evs)} | {mse:.3f} | "
                     f"{median:.3f} | {ct:.2f} | {100 * sr:.1f} % |")
        table.append([task, setting, ckpt, epochs, len(evs), mse, median, ct, sr])
    return "\n".join(lines) + "\n", table


def read_heldout_success(run: Path, checkpoint: str = "last") -> dict | None:
    """The run's held-out success of `checkpoint` as `dgail eval RUN --checkpoint C` wrote it
    (evaluation.heldout_json_path, seed 0): the result over most tasks, then the newest."""
    import json

    found = []
    for path in (run / "eval").glob(f"heldout-{checkpoint}-n*-s0.json"):
        ev = json.loads(path.read_text())
        found.append((int(ev["episodes"]), path.stat().st_mtime, ev))
    return max(found, key=lambda item: item[:2])[2] if found else None


DEFAULTS_MARK = "(its defaults)"
"""Experiment IV's line of a method at its `dgail train` defaults for each N: '<method> (its
defaults)', whichever setting those are at that N."""


def demos_points(infos: list[RunInfo]) -> dict[tuple[str, str], dict[int, list[tuple]]]:
    """Experiment IV's data: per (task, line), number of demos -> (held-out success of the last
    checkpoint, its epoch), one per seed; runs without --num-demos or a held-out result are left
    out. A line is a run's label, or '<method> (its defaults)' for the runs at their method's
    defaults for their N (those count on both); where a task's runs learned from several
    demonstration files, each line '... on <file>' (report_quality tabulates them)."""
    points: dict[tuple[str, str], dict[int, list[tuple]]] = {}
    scored = [(info, read_heldout_success(info.path)) for info in infos if info.num_demos]
    scored = [(info, ev) for info, ev in scored if ev is not None]
    files: dict[str, set] = {}
    for info, _ in scored:
        files.setdefault(info.task, set()).add(info.options.get("demos"))
    for info, ev in scored:
        value = (float(ev["success_rate"]), ev.get("checkpoint_epoch"))
        lines = [info.label] + ([f"{info.method} {DEFAULTS_MARK}"] if info.at_defaults else [])
        if len(files[info.task]) > 1:  # demonstrations of several kinds: never pooled
            lines = [f"{line} on {info.options.get('demos')}" for line in lines]
        for line in lines:
            points.setdefault((info.task, line), {}).setdefault(
                int(info.num_demos), []).append(value)
    return points


def epochs_text(vals: list[tuple]) -> str:
    """The epochs of a point's last checkpoints ((success, epoch) per seed): '40', '6-20', '?'."""
    ep = sorted({x[1] for x in vals if x[1] is not None})
    return "?" if not ep else (f"{ep[0]}" if len(ep) == 1 else f"{ep[0]}-{ep[-1]}")


def point_epoch_labels(by_n: dict[int, list[tuple]]) -> dict[int, str]:
    """Per number of demos, 'E ep' when a line's points were trained for different epochs (so
    the figure says which points are comparable); {} when every point has the same epochs."""
    texts = {n: epochs_text(vals) for n, vals in by_n.items()}
    return {n: f"{t} ep" for n, t in texts.items()} if len(set(texts.values())) > 1 else {}


def plot_demos(points: dict[str, dict[int, list[tuple]]], out: Path, title: str) -> Path:
    """Success against the number of demonstrations (log x; demos_points values, (success,
    epoch) per seed): per method the mean over seeds, the seeds' range shaded, and each point
    labelled with its epochs where a line's points differ in them."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, (method, by_n) in enumerate(sorted(points.items())):
        ns = sorted(by_n)
        vals = [np.array([v[0] for v in by_n[n]]) for n in ns]
        lo, hi = min(map(len, vals)), max(map(len, vals))
        label = f"{method} ({lo if lo == hi else f'{lo}-{hi}'} seed{'s' * (hi > 1)})"
        means = {n: float(v.mean()) for n, v in zip(ns, vals)}
        ax.plot(ns, list(means.values()), marker="o", color=f"C{i % 10}", linewidth=2,
                label=label)
        ax.fill_between(ns, [v.min() for v in vals], [v.max() for v in vals],
                        color=f"C{i % 10}", alpha=0.15)
        for n, text in point_epoch_labels(by_n).items():
            ax.annotate(text, (n, means[n]), fontsize=7,
                        color=f"C{i % 10}", textcoords="offset points",
                        xytext=(4, 5 if i % 2 else -11))  # odd lines above, even below
    ax.set_xscale("log")
    _finish(ax, fig, out, title, "mean over seeds; band: min-max",
            xlabel="demonstrations (episodes)", ylabel="held-out success (last checkpoint)",
            note_top=True)
    return out


def demos_table(points: dict[tuple[str, str], dict[int, list[tuple]]]) -> str:
    """Markdown: per task, line (method at its defaults, or setting) and number of demos,
    held-out success over the seeds and the epochs their last checkpoints were taken at."""
    lines = ["| task | method | demos | seeds | epochs | held-out success, mean | min | max |",
             "|---|---|---|---|---|---|---|---|"]
    order = sorted(points, key=lambda key: (key[0], DEFAULTS_MARK not in key[1], key[1]))
    for task, method in order:
        for n, vals in sorted(points[(task, method)].items()):
            v = np.array([x[0] for x in vals])
            lines.append(f"| {task} | {method} | {n} | {len(v)} | {epochs_text(vals)} | "
                         f"{100 * v.mean():.1f} % | {100 * v.min():.1f} % | "
                         f"{100 * v.max():.1f} % |")
    return "\n".join(lines) + "\n"


VIDEO_DIR = "videos"
"""Where `dgail eval RUN --video RUN/videos` puts a run's MP4s and preview, for the report."""


def video_previews(infos, out: Path) -> str:
    """Copy each run's GIF previews (RUN/videos/*-preview.gif) to `out` and return a markdown
    page embedding them, with links to the run's MP4s; '' if no run has videos."""
    import shutil

    lines = []
    for info in sorted(infos, key=lambda i: (i.task, i.setting, i.seed)):
        folder = Path(info.path) / VIDEO_DIR
        for gif in sorted(folder.glob("*-preview.gif")):
            out.mkdir(parents=True, exist_ok=True)
            name = f"{info.task}_{info.setting}_s{info.seed}".replace(" ", "_").replace("=", "-")
            shutil.copyfile(gif, out / f"{name}.gif")
            videos = ", ".join(f"[{p.name}]({p.resolve()})" for p in sorted(folder.glob("*.mp4")))
            lines += [f"### {info.task}, {info.setting}, seed {info.seed}", "",
                      f"![{name}]({VIDEO_DIR}/{name}.gif)", "", f"MP4s: {videos or 'none'}", ""]
    return "# Rollouts\n\n" + "\n".join(lines) if lines else ""


def build_report(paths: list[str | Path], out: str | Path, beta: float = 0.9) -> list[Path]:
    """Every figure and table from the runs found in `paths`; returns the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    infos = find_runs(paths)
    written: list[Path] = []
    curves = {}
    for info in infos:
        try:
            curves[info.path] = load_curve(info.path, f"{info.setting} s{info.seed}")
        except DgailError:
            continue  # a run with no completed epoch yet
    for task in sorted({i.task for i in infos}):
        runs = [i for i in infos if i.task == task and i.path in curves]
        by_setting: dict[str, list[Curve]] = {}
        for i in runs:
            by_setting.setdefault(i.setting, []).append(curves[i.path])
        if by_setting:
            written.append(plot_methods(by_setting, out / f"fig4_success_{task}.png",
                                        f"{task}: success per epoch"))
        for setting, cs in sorted(by_setting.items()):
            if len(cs) > 1:
                name = setting.replace(" ", "_").replace("=", "-")
                written.append(plot_seeds(cs, out / f"fig67_seeds_{task}_{name}.png",
                                          f"{task}, {setting}: seeds"))
        evals = [(i, e) for i in runs for e in read_imitation_evals(i.path)]
        if evals:
            best = [e for i, e in evals if i.method == "dgail"] or [e for _, e in evals]
            written.append(plot_trajectories(best, out / f"fig5_trajectories_{task}.png",
                                             f"{task}: end-effector paths, expert (dashed) vs "
                                             f"policy (solid), goal *"))
    ordered = sorted((i for i in infos if i.path in curves),
                     key=lambda i: (i.task, i.setting, i.seed))
    several_tasks = len({i.task for i in ordered}) > 1
    all_curves = [replace(curves[i.path], label=f"{i.task}: {curves[i.path].label}")
                  if several_tasks else curves[i.path] for i in ordered]
    points = demos_points(infos)
    for task in sorted({t for t, _ in points}):
        lines = {m: by_n for (t, m), by_n in points.items() if t == task}
        defaults = {m: by_n for m, by_n in lines.items() if DEFAULTS_MARK in m}
        settings = {m: by_n for m, by_n in lines.items() if DEFAULTS_MARK not in m}
        # the figure: each method at its defaults where runs are; every setting beside it
        figures = [("", defaults, "methods at their defaults"),
                   ("_settings", settings, "by setting")] if defaults else \
            [("", settings, "by setting")]
        for name, drawn, what in figures:
            if any(len(by_n) > 1 for by_n in drawn.values()):
                written.append(plot_demos(drawn, out / f"fig_demos_{task}{name}.png",
                                          f"{task}: success vs demonstrations, {what}"))
    if points:
        (out / "demos.md").write_text(demos_table(points))
        written.append(out / "demos.md")
    (out / "milestones.md").write_text(milestone_table(all_curves))
    write_csv(all_curves, out / "curves.csv")
    written += [out / "milestones.md", out / "curves.csv"]
    previews = video_previews(infos, out / "videos")
    if previews:
        (out / "videos.md").write_text(previews)
        written.append(out / "videos.md")
    evals = [(i, e) for i in infos for e in read_imitation_evals(i.path)]
    if evals:
        md, table = imitation_table(evals)
        (out / "imitation.md").write_text(md)
        with open(out / "imitation.csv", "w", newline="") as f:
            csv.writer(f).writerows(table)
        written += [out / "imitation.md", out / "imitation.csv"]
    return written
