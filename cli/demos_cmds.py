"""`dgail demos record|info|validate|compare|export|merge|filter|split|view`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.markup import escape
from rich.table import Table

from dgail_cli.app import console, demos_app, err_console, user_errors
from dgail_cli.progress import RecordProgress


@demos_app.command("record")
@user_errors
def demos_record(
    env: str = typer.Option("push", "--env", help="Task name."),
    n: int = typer.Option(1000, "--n", help="Episodes to record."),
    expert: str = typer.Option("builtin", help="'builtin', a checkpoint file, a run directory, "
                                               "or 'keyboard' (a scripted keyboard-style "
                                               "demonstrator, the stand-in for a person)."),
    out: Optional[Path] = typer.Option(None, help="Output file (.h5) or LeRobot directory; "
                                                  "default <env>.h5"),
    fmt: str = typer.Option("hdf5", "--format", help="hdf5 or lerobot."),
    seed: int = typer.Option(0, help="Selects the recording task seeds."),
    noise: float = typer.Option(0.0, help="Gaussian noise on the expert's actions (std)."),
    only_success: bool = typer.Option(False, "--only-success", help="Keep successes only."),
    n_envs: int = typer.Option(20, "--n-envs"),
    workers: int = typer.Option(2),
    force: bool = typer.Option(False, help="Overwrite an existing output."),
    resume: bool = typer.Option(False, help="Finish an interrupted recording."),
    camera: Optional[list[str]] = typer.Option(
        None, "--camera", help="Also store frames from this camera ('default': the env's "
                               "viewer; or a model camera, e.g. external_camera_0); repeat for "
                               "more. Rendering needs EGL (README)."),
    image_size: tuple[int, int] = typer.Option((128, 128), "--image-size",
                                               help="Frame height and width (with --camera)."),
):
    """Record expert demonstrations (state, goal, action, success; with --camera, frames) for a
    task."""
    from dgail.recording.experts import RecordConfig, record_demos

    if fmt not in ("hdf5", "lerobot"):
        from dgail.errors import DgailError

        raise DgailError(f"--format must be hdf5 or lerobot, not {fmt!r}")
    if out is None:
        out = Path(f"{env}.h5" if fmt == "hdf5" else f"{env}_lerobot")
    config = RecordConfig(task=env, n=n, expert=expert, seed=seed, noise=noise,
                          only_success=only_success, n_envs=n_envs, workers=workers,
                          cameras=tuple(camera or ()), image_size=tuple(image_size))
    h5_out = out if fmt == "hdf5" else out.with_name(out.name + ".h5")
    if fmt == "lerobot":
        from dgail.data.lerobot import check_export_target, require_lerobot

        require_lerobot()
        check_export_target(out, force)
    progress = RecordProgress(console, n)

    try:
        path = record_demos(config, h5_out, force=force, resume=resume, on_batch=progress)
    except KeyboardInterrupt:
        progress.stop()
        err_console.print(f"interrupted: completed episodes are kept; run the same command with "
                          f"--resume to finish {h5_out}")
        raise typer.Exit(130) from None
    finally:
        progress.stop()
    if fmt == "lerobot":
        from dgail.data.lerobot import export_lerobot

        export_lerobot(path, out, force=force)
        path.unlink()
        path = out
    print_info(path)


@demos_app.command("teleop")
@user_errors
def demos_teleop(
    env: str = typer.Option("push", "--env", help="Task name."),
    out: Path = typer.Option(..., "--out", help="The HDF5 file the kept episodes go to."),
    seed: int = typer.Option(0, help="Selects the recording task seeds (as `record`)."),
    host: str = typer.Option("127.0.0.1", help="Address to bind; anything but 127.0.0.1 lets "
                                               "other machines reach the page (the token still "
                                               "guards it)."),
    port: int = typer.Option(8765),
    person: str = typer.Option("human", help="Who demonstrates (the file's expert name)."),
    size: int = typer.Option(480, help="Height and width of the page's view."),
    camera: Optional[list[str]] = typer.Option(
        None, "--camera", help="Also store frames from this camera with each kept episode (as "
                               "`record --camera`)."),
    image_size: tuple[int, int] = typer.Option((128, 128), "--image-size"),
    force: bool = typer.Option(False, help="Overwrite an existing output."),
    resume: bool = typer.Option(False, help="Continue an interrupted recording's kept episodes."),
):
    """Record demonstrations yourself: a local web page shows the scene and takes the keyboard
    (one step per key press); kept episodes are written as `dgail demos record` writes them."""
    from dgail.teleop.app import serve
    from dgail.teleop.recording import TeleopRecording

    recording = TeleopRecording(env, out, seed=seed, resume=resume, force=force, size=size,
                            cameras=tuple(camera or ()), image_size=tuple(image_size),
                            person=person)
    if host not in ("127.0.0.1", "localhost", "::1"):
        err_console.print(f"[bold yellow]warning:[/] binding {escape(host)}: other machines can "
                          f"reach this page; anyone with the URL's token can drive it")
    console.print(f"{recording.kept} episodes kept so far; each one goes to {recording.parts} at "
                  f"once, the file {out} is written by the page's Finish")
    try:
        serve(recording, host=host, port=port, announce=console.print)
    finally:
        recording.close()
    if not out.exists():
        console.print(f"stopped before Finish: the kept episodes wait in {recording.parts}; "
                      f"continue with --resume")


@demos_app.command("info")
@user_errors
def demos_info(
    path: Path = typer.Argument(..., help="An .h5 file, a LeRobot or a Minari directory."),
    episodes: Optional[str] = typer.Option(
        None, "--episodes", help="Also list these episodes (e.g. 0:20,35; ':' for all): seed, "
                                 "success, first success step."),
):
    """Summary of a demonstration dataset (with --episodes, one line per episode)."""
    print_info(path, episodes)


def print_info(path: Path, episodes: str | None = None) -> None:
    from dgail.data import load_demos

    demos = load_demos(path)
    chosen = None
    if episodes is not None:  # checked before anything is printed
        from dgail.data.curate import parse_episodes

        chosen = parse_episodes(episodes, demos.n_episodes)
    info = demos.summary()
    table = Table(title=str(path), show_header=False)
    table.add_column("key", style="bold")
    table.add_column("value")
    steps = info["mean_steps_to_success"]
    rows = [
        ("task", f"{info['task']} ({info['env_id']})"),
        ("episodes", str(info["episodes"])),
        ("steps", str(info["steps"])),
        ("success rate", f"{100 * info['success_rate']:.2f} % (final step)"),
        ("mean steps to success", "n/a" if steps is None else f"{steps:.2f}"),
        ("action min", np.array2string(np.array(info["action_min"]), precision=3)),
        ("action max", np.array2string(np.array(info["action_max"]), precision=3)),
        ("expert", str(info["expert"])),
        ("record seed", str(info["record_seed"])),
        ("cameras", ", ".join(f"{c} {h}x{w}" for c, (h, w) in info["cameras"].items())
         or "none (states only)"),
        ("created", str(info["created"])),
    ]
    for key, value in rows:
        table.add_row(key, value)
    console.print(table)
    if chosen is not None:
        print_episodes(demos, chosen)


def print_episodes(demos, chosen) -> None:
    from dgail.data.curate import first_success_steps

    first = first_success_steps(demos)
    table = Table(title=f"{len(chosen)} of {demos.n_episodes} episodes")
    for col in ("episode", "seed", "success (last step)", "first success step"):
        table.add_column(col, justify="right")
    for i in chosen:
        table.add_row(str(i), str(demos.seeds[i]), "yes" if demos.is_success[i, -1] > 0.5 else
                      "no", str(first[i]) if first[i] > 0 else "never")
    console.print(table)


@demos_app.command("compare")
@user_errors
def demos_compare(
    path: Path = typer.Argument(..., help="Demonstrations to measure (.h5 or LeRobot)."),
    reference: Path = typer.Argument(..., help="Demonstrations of the same tasks to measure "
                                               "against (the same record --seed)."),
    episodes: int = typer.Option(500, help="The first N common episodes."),
    json_out: Optional[Path] = typer.Option(None, "--json", help="Also write the numbers here."),
):
    """Trajectory MSE of PATH against REFERENCE on the same tasks, in every reading of the
    paper's MSE (cm^2, per coordinate, m^2, successful tasks only, median, RMSE), with success
    and completion time: e.g. the expert against a noisier run of itself."""
    import json

    from dgail.data import load_demos
    from dgail.evaluation import compare_demos

    result = compare_demos(load_demos(path), load_demos(reference), episodes)
    table = Table(title=f"{path} against {reference} ({result['episodes']} tasks)")
    table.add_column("reading")
    table.add_column("value", justify="right")
    for key, label in [("mse_cm2", "MSE, cm^2 (dgail's)"),
                       ("mse_cm2_per_coordinate", "MSE per coordinate, cm^2"),
                       ("mse_m2", "MSE, m^2"),
                       ("mse_cm2_both_successful", "MSE, cm^2, tasks both succeed"),
                       ("mse_cm2_median", "median task MSE, cm^2"),
                       ("rmse_cm", "mean task RMSE, cm")]:
        table.add_row(label, f"{result[key]:.4g}")
    table.add_row("tasks both succeed", str(result["both_successful_tasks"]))
    table.add_row("success rate / reference", f"{100 * result['success_rate']:.1f} % / "
                                              f"{100 * result['reference_success_rate']:.1f} %")
    table.add_row("completion time / reference", f"{result['completion_time']:.2f} / "
                                                 f"{result['reference_completion_time']:.2f}")
    console.print(table)
    if json_out is not None:
        if json_out.exists():
            err_console.print(f"[bold red]error:[/] {escape(str(json_out))} exists; not "
                              "overwritten", highlight=False)
            raise typer.Exit(2)
        json_out.parent.mkdir(parents=True, exist_ok=True)
        json_out.write_text(json.dumps(result, indent=2) + "\n")
        console.print(f"wrote {json_out}")


@demos_app.command("validate")
@user_errors
def demos_validate(path: Path = typer.Argument(..., help="An .h5 file or a LeRobot directory.")):
    """Check every key, shape, dtype, finiteness and the success-rate attribute."""
    from dgail.data import is_lerobot_dir, validate_demos

    if is_lerobot_dir(path):
        from dgail.data.lerobot import validate_lerobot

        problems = validate_lerobot(path)
    else:
        problems = validate_demos(path)
    if problems:
        for problem in problems:
            err_console.print(f"[bold red]invalid:[/] {escape(problem)}", highlight=False,
                              soft_wrap=True)
        raise typer.Exit(2)
    console.print(f"[green]valid[/]: {path}")


@demos_app.command("export")
@user_errors
def demos_export(
    path: Path = typer.Argument(..., help="Demonstrations: an .h5 file or a LeRobot directory."),
    to: str = typer.Option("lerobot", "--to", help="Target format: lerobot, hdf5 or minari."),
    out: Optional[Path] = typer.Argument(
        None, help="Output: a LeRobot or Minari dataset directory, or an .h5 file (not with "
                   "--install)."),
    repo_id: Optional[str] = typer.Option(None, "--repo-id", help="LeRobot repo id (local only)."),
    dataset_id: Optional[str] = typer.Option(
        None, "--dataset-id", help="--to minari: the dataset id (default: OUT's name, with -v0 "
                                   "added unless it ends in -v<k>; with --install "
                                   "dgail/<task>/<PATH's name>-v0). With --install: "
                                   "namespace/name-vN, e.g. dgail/push/expert-v0."),
    install: bool = typer.Option(
        False, "--install", help="--to minari: write the dataset into Minari's local datasets "
                                 "root ($MINARI_DATASETS_PATH, else ~/.minari/datasets) under "
                                 "--dataset-id, for minari.load_dataset(id), `minari list local` "
                                 "and `minari show ID`; an existing id is refused."),
    author: str = typer.Option("dgail", help="--to minari: the dataset's author (metadata)."),
    author_email: Optional[str] = typer.Option(
        None, "--author-email", help="--to minari: the author's email (metadata; default none)."),
    workers: int = typer.Option(2, help="--to hdf5: processes re-rendering camera frames."),
    force: bool = typer.Option(False, help="Replace an existing output (not with --install)."),
):
    """Export demonstrations: to LeRobot through the official `lerobot` package, to a Minari
    dataset through the `minari` package (a directory, or by id into Minari's local datasets
    with --install), or to HDF5 (camera frames re-rendered from each episode's seed and
    actions, lossless)."""
    from dgail.errors import DgailError

    if install:
        if to != "minari":
            raise DgailError("--install is for --to minari (Minari's local datasets)")
        if out is not None or force:
            raise DgailError("--install writes into Minari's local datasets by --dataset-id: "
                             "give no OUT, and no --force (an existing id is never replaced)")
        from dgail.data.convert import install_minari

        with console.status("writing the Minari dataset"):
            dataset_id, where = install_minari(path, dataset_id, author=author,
                                               author_email=author_email)
        console.print(f"installed Minari dataset {dataset_id} at {where} "
                      f"(minari.load_dataset('{dataset_id}'), minari show {dataset_id})")
        print_info(where)
        return
    if out is None:
        raise DgailError("give OUT, the dataset or file to write (or --to minari --install)")
    if to == "lerobot":
        from dgail.data.lerobot import export_lerobot

        export_lerobot(path, out, repo_id=repo_id, force=force)
        console.print(f"wrote LeRobot dataset {out}")
    elif to == "hdf5":
        from dgail.recording.cameras import export_hdf5

        with console.status(f"writing {out}"):
            export_hdf5(path, out, force=force, workers=workers)
        print_info(out)
    elif to == "minari":
        from dgail.data.convert import export_minari

        with console.status(f"writing {out}"):
            export_minari(path, out, dataset_id=dataset_id, force=force, author=author,
                          author_email=author_email)
        console.print(f"wrote Minari dataset {out} (minari.MinariDataset('{out}/data'))")
        print_info(out)
    else:
        raise DgailError(f"--to must be 'lerobot', 'hdf5' or 'minari', not {to!r}")


@demos_app.command("merge")
@user_errors
def demos_merge(
    paths: list[Path] = typer.Argument(..., help="Datasets of one task, merged in this order."),
    out: Path = typer.Option(..., "--out", help="The merged .h5 file."),
    drop_images: bool = typer.Option(False, "--drop-images",
                                     help="Keep the states only when the camera sets differ."),
    force: bool = typer.Option(False, help="Overwrite an existing output."),
):
    """Merge datasets of the same task into a new file (each episode keeps its source file and
    index; the success rate is recomputed)."""
    from dgail.data.curate import merge_demos

    with console.status(f"writing {out}"):
        merge_demos(paths, out, drop_images=drop_images, force=force)
    print_info(out)


@demos_app.command("filter")
@user_errors
def demos_filter(
    path: Path = typer.Argument(..., help="The dataset to filter (never modified)."),
    out: Path = typer.Option(..., "--out", help="The filtered .h5 file."),
    success_only: bool = typer.Option(False, "--success-only",
                                      help="Keep episodes successful at their last step."),
    episodes: Optional[str] = typer.Option(None, "--episodes",
                                           help="Keep these, in this order: e.g. 0:100,250."),
    max_steps: Optional[int] = typer.Option(
        None, "--max-steps-to-success", help="Keep episodes first successful by this step."),
    seeds: Optional[str] = typer.Option(None, "--seeds",
                                        help="Keep episodes reset with these seeds (a,b,...)."),
    force: bool = typer.Option(False, help="Overwrite an existing output."),
):
    """Keep the episodes that pass every given filter, in a new file; selecting nothing is an
    error."""
    from dgail.data.curate import filter_demos
    from dgail.errors import DgailError

    seed_list = None
    if seeds is not None:
        try:
            seed_list = [int(s) for s in seeds.split(",") if s.strip()]
        except ValueError:
            raise DgailError(f"--seeds: expected integers separated by commas, not "
                             f"{seeds!r}") from None
    with console.status(f"writing {out}"):
        filter_demos(path, out, success_only, episodes, max_steps, seed_list, force=force)
    print_info(out)


@demos_app.command("split")
@user_errors
def demos_split(
    path: Path = typer.Argument(..., help="The dataset to split (never modified)."),
    val: float = typer.Option(0.1, "--val", help="Share of episodes for validation."),
    seed: int = typer.Option(0, help="Selects the validation episodes."),
    out_dir: Path = typer.Option(..., "--out-dir",
                                 help="Gets <name>-train.h5 and <name>-val.h5."),
    force: bool = typer.Option(False, help="Overwrite existing outputs."),
):
    """A disjoint train / validation split (the same for the same --seed); train with
    `dgail train --demos TRAIN --val-demos VAL` to see over-fitting in metrics.csv."""
    from dgail.data.curate import split_demos

    with console.status(f"writing {out_dir}"):
        train, held = split_demos(path, out_dir, val=val, seed=seed, force=force)
    for written in (train, held):
        print_info(written)


@demos_app.command("view")
@user_errors
def demos_view(
    path: Path = typer.Argument(..., help="A dataset (any format dgail reads)."),
    episode: int = typer.Option(0, "--episode", help="Which episode (0-based)."),
    video: Path = typer.Option(..., "--video", help="The MP4 to write."),
    size: int = typer.Option(480, help="Frame height and width."),
    camera: str = typer.Option("default", help="'default' (the env's viewer) or a model camera."),
    force: bool = typer.Option(False, help="Overwrite an existing video."),
):
    """Render a recorded episode to MP4 by replaying its seed and actions (needs EGL, README)."""
    from dgail.errors import DgailError
    from dgail.render import demo_video

    if video.exists() and not force:
        raise DgailError(f"{video}: exists; pass --force to overwrite it")
    with console.status(f"rendering episode {episode} of {path}"):
        demo_video(path, episode, video, size=size, camera=camera)
    console.print(f"wrote {video}")
