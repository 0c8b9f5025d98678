"""The Typer app, its consoles and what every command shares: user errors as one line and exit
code 2, the invoked command for the record, JSON and table output."""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape

from dgail.errors import DgailError

console = Console()
err_console = Console(stderr=True)

app = typer.Typer(no_args_is_help=False, add_completion=False, pretty_exceptions_enable=False,
                  help="Deterministic generative adversarial imitation learning on Fetch tasks.")
expert_app = typer.Typer(no_args_is_help=True, help="Train, evaluate and load DDPG+HER experts.")
app.add_typer(expert_app, name="expert")
demos_app = typer.Typer(no_args_is_help=True, help="Record, inspect, validate and export demos.")
app.add_typer(demos_app, name="demos")


def user_errors(fn):
    """Turn a DgailError into a one-line message and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except DgailError as exc:
            err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False,
                              soft_wrap=True)
            raise typer.Exit(2) from None

    return wrapper


def invoked_command(ctx: typer.Context) -> str:
    """The running command with every option spelled out, e.g. for a run's config.json."""
    names, node = [], ctx
    while node.parent is not None:  # the subcommands' names, whatever the program was called
        names.append(node.info_name)  # (`dgail`, `python -m dgail`, ...)
        node = node.parent
    words = ["dgail", *reversed(names)]
    for name, value in ctx.params.items():
        if value is None or value is False:
            continue
        flag = "--" + name.replace("_", "-")
        words += [flag] if value is True else [flag, str(value)]
    return " ".join(words)


def write_json_out(doc: dict, path: Optional[Path]) -> None:
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=2) + "\n")
        console.print(f"wrote {path}")


def print_eval_table(result: dict, title: str) -> None:
    """A held-out evaluation (dgail.evaluation.evaluate_checkpoint's result) as a table."""
    from rich.table import Table

    table = Table(title=title)
    for col in ("episodes", "success rate", "at any step",
                "steps to first success", "completion time"):
        table.add_column(col, justify="right")
    table.add_row(str(result["episodes"]), f"{100 * result['success_rate']:.2f} %",
                  f"{100 * result['ever_success_rate']:.2f} %",
                  f"{result['mean_steps_to_success']:.2f}", f"{result['completion_time']:.2f}")
    console.print(table)
    console.print(f"policy: {result['policy']}  seeds "
                  f"{result['seed_range'][0]}..{result['seed_range'][1]} (held out)")
    o = result.get("outcomes")
    if o:
        line = f"failures: {o['failures']} of {result['episodes']}"
        if o["failures"]:
            line += (f", {o['lost_after_success']} of them met the goal and left it; the object "
                     f"ends {o['final_distance_cm_median_of_failures']:.1f} cm from the goal "
                     f"(median of failures; success within 5 cm)")
        console.print(line)
        console.print("success by the object's start distance to the goal: " + ", ".join(
            f"{_distance_bin(b)} {100 * b['success_rate']:.0f} % ({b['episodes']})"
            for b in o["by_start_distance"] if b["episodes"]))


def _distance_bin(b: dict) -> str:
    return (f">= {b['from_cm']:.0f} cm" if b["to_cm"] is None
            else f"{b['from_cm']:.0f}-{b['to_cm']:.0f} cm")


def video_help():
    """The --video options of `dgail eval` and `dgail expert eval` (Typer options)."""
    return {
        "video": typer.Option(None, "--video", help="Also write MP4s of the first held-out "
                                                    "tasks (and a GIF preview) to this folder."),
        "video_episodes": typer.Option(4, "--video-episodes", help="Episodes to film."),
        "size": typer.Option(480, "--size", help="Video frame size in pixels (square)."),
        "camera": typer.Option("default", "--camera", help="'default' (the env's viewer) or a "
                                                           "model camera, e.g. external_camera_0."),
    }


def write_videos(policy: str, video: Path, episodes: int, seed: int, task: Optional[str],
                 size: int, camera: str) -> None:
    """Film a policy (dgail.render.policy_videos) and list the files."""
    from dgail.render import policy_videos

    with console.status(f"rendering {episodes} episodes at {size} x {size}"):
        paths = policy_videos(policy, video, episodes, seed, task=task, size=size, camera=camera)
    for path in paths:
        console.print(f"wrote {path}")
