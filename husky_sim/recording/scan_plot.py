"""Bird's-eye PNG of one LiDAR scan, points coloured by ground-truth class."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from husky_sim.sim.semantics import CLASS_NAMES, CLASS_PALETTE


def plot_scan_birdseye(
    points: np.ndarray, out_path: Path, title: str = "", extent: float = 30.0
) -> Path:
    """Top view (sensor frame, x forward up the page) of a structured point array."""
    figure = Figure(figsize=(7, 7), dpi=110)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    palette = CLASS_PALETTE / 255.0
    labels = points["label"].astype(int)
    axes.scatter(-points["y"], points["x"], s=0.3, c=palette[labels], linewidths=0)
    for class_id in np.unique(labels):
        axes.scatter([], [], s=20, color=palette[class_id], label=CLASS_NAMES[class_id])
    axes.plot([0], [0], marker="^", color="black", markersize=8)
    axes.set_xlim(-extent, extent)
    axes.set_ylim(-extent, extent)
    axes.set_aspect("equal")
    axes.set_xlabel("left <- y (m) -> right")
    axes.set_ylabel("x forward (m)")
    axes.legend(loc="upper right", fontsize=8, markerscale=1.0)
    axes.set_title(title or f"{points.size} points")
    figure.savefig(out_path)
    return out_path
