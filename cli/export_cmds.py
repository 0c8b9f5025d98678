"""`dgail export` (also `dgail expert export`): a run's policy as a standalone, measured file,
and/or as an ONNX graph with its input pipeline (`--onnx`)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from dgail_cli.app import app, console, expert_app, print_eval_table, user_errors


@user_errors
def export_policy(
    source: str = typer.Argument(..., help="A run directory (an expert's or any method's), a "
                                           "checkpoint file or builtin:NAME."),
    out: Optional[Path] = typer.Argument(None, help="Policy file to write (.safetensors); may be "
                                                    "left out with --onnx."),
    onnx: Optional[Path] = typer.Option(
        None, "--onnx", help="Also (or only) write the policy with its input pipeline as an ONNX "
                             "graph: observation, achieved_goal, desired_goal -> action "
                             "(docs/export.md; needs the onnx extra: onnx, onnxruntime). "
                             "Default: none."),
    episodes: int = typer.Option(1000, help="Held-out episodes to measure and record in OUT "
                                            "(not for --onnx alone)."),
    checkpoint: Optional[str] = typer.Option(
        None, help="Of a run directory: best (by monitor success; the default), last or epoch-N."),
    norm_clip: Optional[float] = typer.Option(
        None, "--norm-clip", help="Clip the normalised inputs at +-this many std instead of the "
                                  "clip trained with (recorded in the file)."),
    force: bool = typer.Option(False, help="Overwrite existing files."),
):
    """Write a run's policy as a standalone file (loadable by `dgail eval`, and as an expert),
    its held-out success measured and recorded in it (how the builtin policies are made); with
    --onnx, as an ONNX graph that runs without torch and dgail."""
    from dgail.errors import DgailError
    from dgail.export import check_target

    if out is None and onnx is None:
        raise DgailError("nothing to write: give OUT (a .safetensors policy file) and/or "
                         "--onnx FILE")
    if out is not None and onnx is not None and out.resolve() == onnx.resolve():
        raise DgailError(f"OUT and --onnx name the same file {out}")
    for target in (out, onnx):  # both checked before either is written
        if target is not None:
            check_target(target, force)
    if out is not None:
        from dgail.export import export_policy as export

        result = export(source, out, episodes, checkpoint=checkpoint, norm_clip=norm_clip,
                        force=force)
        print_eval_table(result, f"{result['method']} {result['task']}")
        console.print(f"wrote {out}")
    if onnx is not None:
        from dgail.export_onnx import export_onnx

        with console.status(f"writing {onnx}"):
            props = export_onnx(source, onnx, checkpoint=checkpoint, norm_clip=norm_clip,
                                force=force)
        console.print(f"wrote {onnx} ({props['method']} policy for {props['env_id']}, from "
                      f"{props['source_checkpoint']}; run it with docs/examples/"
                      f"run_onnx_policy.py {onnx})")


app.command("export")(export_policy)
expert_app.command("export")(export_policy)  # the same command
