"""Matplotlib plumbing shared by the plots, the animation and the report.

Figures are made with ``matplotlib.figure.Figure`` on an Agg canvas, never
through pyplot: no global figure registry, no GUI backend, nothing to close.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Colormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from formflight._atomic import atomic_path
from formflight.viz.runinfo import RunInfo

# One colour and label per event kind, the same on every time axis.
EVENT_STYLE = {
    "rotor_failure": ("tab:red", "rotor failure"),
    "failure_detected": ("tab:orange", "failure detected"),
    "slot_move": ("tab:blue", "slot move"),
    "touchdown": ("tab:green", "touchdown"),
    "crash": ("black", "crash"),
    "divergence": ("tab:purple", "divergence"),
    "motor_cut": ("tab:brown", "motors cut"),
}
WIND_COLOUR = "tab:cyan"
DPI = 110


def new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` inches on an Agg canvas."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def drone_colours(n: int) -> np.ndarray:
    """One RGBA colour per drone ``(n, 4)``: qualitative up to 20 drones, a colour map beyond."""
    from matplotlib import colormaps

    cmap: Colormap
    if n <= 10:
        cmap = colormaps["tab10"]
        return np.array([cmap(i) for i in range(n)])
    if n <= 20:
        cmap = colormaps["tab20"]
        return np.array([cmap(i) for i in range(n)])
    cmap = colormaps["viridis"]
    return np.array([cmap(x) for x in np.linspace(0.0, 1.0, n)])


def mark_events(ax: Axes, info: RunInfo, drone_ids: tuple[str, ...]) -> list[Line2D | Patch]:
    """Shade wind spans and draw event instants on a time axis; legend handles, one per kind."""
    handles: list[Line2D | Patch] = []
    for w in info.winds:
        ax.axvspan(w.start, w.end, color=WIND_COLOUR, alpha=0.15, lw=0)
    if info.winds:
        handles.append(Patch(color=WIND_COLOUR, alpha=0.3, label="wind / gust"))
    seen: set[str] = set()
    for e in info.instants:
        colour, label = EVENT_STYLE.get(e.kind, ("grey", e.kind))
        ax.axvline(e.time, color=colour, lw=0.9, ls=":", alpha=0.9)
        if e.kind not in seen:
            seen.add(e.kind)
            who = drone_ids[e.drone] if 0 <= e.drone < len(drone_ids) else "swarm"
            first = f"{label} ({who}, {e.time:.1f} s)"
            handles.append(Line2D([], [], color=colour, ls=":", label=first))
    return handles


def save_png(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG to ``path`` through a temporary name, so no half file is seen."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    return path
