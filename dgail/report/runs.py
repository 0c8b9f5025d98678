"""Run directories for the report: found under the given paths, each described (method, task,
seed, zetas, number of demonstrations, preset) and compared by its config.json with the
runs of the same setting (the options where it departs) and with its method's `dgail train`
defaults."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from dgail.errors import DgailError
from dgail.runs import RunDir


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
