"""The ``plot`` and ``animate`` commands: pictures of a saved run."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer


def plot_command(
    result_file: Annotated[Path, typer.Argument(help="A result.nc written by `formflight run`.")],
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="Folder for the PNGs (default: the file's).")
    ] = None,
) -> None:
    """Plot a saved run: 3D trajectories, position vs setpoint, error, separation, thrusts."""
    from formflight.errors import FormflightError
    from formflight.io.results import load
    from formflight.report import staged_folder
    from formflight.viz.plots import plot_result

    result = load(result_file)
    out = out_dir if out_dir is not None else result_file.parent
    if out.exists() and not out.is_dir():
        raise FormflightError(f"{out}: --out: exists and is not a folder")
    # All the PNGs or none: an interrupted plot leaves no half set.
    with staged_folder(out) as stage:
        names = [p.name for p in plot_result(result, stage)]
    for name in names:
        sys.stdout.write(f"{out / name}\n")


def animate_command(
    result_file: Annotated[Path, typer.Argument(help="A result.nc written by `formflight run`.")],
    out_file: Annotated[
        Path | None,
        typer.Option("--out", help="An .mp4 (needs ffmpeg) or .gif; default next to the file."),
    ] = None,
    fps: Annotated[int, typer.Option(help="Frames per second.", min=1, max=30)] = 12,
    frames: Annotated[int, typer.Option(help="Most frames, sampled evenly.", min=2)] = 100,
) -> None:
    """Animate a saved run in 3D: drones, setpoints, tree, failures, time."""
    from formflight.io.results import load
    from formflight.viz.animate import animate_result, default_suffix

    result = load(result_file)
    out = out_file if out_file is not None else result_file.with_suffix(default_suffix())
    sys.stdout.write(f"{animate_result(result, out, fps=fps, max_frames=frames)}\n")
