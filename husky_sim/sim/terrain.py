"""Terrain heights: seeded fractal noise, or a grid read from .npy (metres) / .png (grey levels)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from husky_sim.errors import InputError
from husky_sim.sim.world_config import TerrainConfig


@dataclass(frozen=True)
class HeightGrid:
    """Terrain heights (m) on a regular grid centred on the origin.

    `heights[row, col]` is the height at x = -half_x + col * dx, y = -half_y + row * dy (rows
    along +y), the layout of a MuJoCo heightfield.
    """

    heights: np.ndarray
    half_x: float
    half_y: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # type: ignore[return-value]

    def height_at(self, x: float | np.ndarray, y: float | np.ndarray) -> np.ndarray:
        """Bilinearly interpolated height (m) at local (x, y); clamped at the grid edge."""
        rows, cols = self.heights.shape
        u = (np.asarray(x, dtype=float) + self.half_x) / (2.0 * self.half_x) * (cols - 1)
        v = (np.asarray(y, dtype=float) + self.half_y) / (2.0 * self.half_y) * (rows - 1)
        u = np.clip(u, 0.0, cols - 1.000001)
        v = np.clip(v, 0.0, rows - 1.000001)
        c0 = np.floor(u).astype(int)
        r0 = np.floor(v).astype(int)
        fu, fv = u - c0, v - r0
        h = self.heights
        top = h[r0, c0] * (1 - fu) + h[r0, c0 + 1] * fu
        bottom = h[r0 + 1, c0] * (1 - fu) + h[r0 + 1, c0 + 1] * fu
        return top * (1 - fv) + bottom * fv


def fractal_heights(
    rows: int, cols: int, amplitude: float, roughness: float, rng: np.random.Generator
) -> np.ndarray:
    """Fractal (1/f^beta spectrum) heights in [0, amplitude], shape (rows, cols).

    Spectral synthesis: white Gaussian noise filtered in the Fourier domain by f^(-roughness / 2)
    per axis-radius, the standard way to make fractional-Brownian terrain.
    """
    noise = rng.standard_normal((rows, cols))
    fy = np.fft.fftfreq(rows)[:, None]
    fx = np.fft.rfftfreq(cols)[None, :]
    radius = np.hypot(fx, fy)
    radius[0, 0] = 1.0
    spectrum = np.fft.rfft2(noise) * radius ** (-roughness / 2.0)
    spectrum[0, 0] = 0.0
    surface = np.fft.irfft2(spectrum, s=(rows, cols))
    span = surface.max() - surface.min()
    if span <= 0:
        return np.zeros((rows, cols))
    return (surface - surface.min()) / span * amplitude


def load_height_file(path: Path, amplitude: float) -> np.ndarray:
    """Heights (m) from an .npy grid (metres) or a greyscale .png scaled to [0, amplitude]."""
    if not path.is_file():
        raise InputError(f"terrain.file: file not found: {path}")
    if path.suffix.lower() == ".npy":
        heights = np.load(path).astype(float)
    elif path.suffix.lower() == ".png":
        import matplotlib.image

        image = matplotlib.image.imread(str(path)).astype(float)
        if image.ndim == 3:
            image = image[..., :3].mean(axis=2)
        span = image.max() - image.min()
        heights = (image - image.min()) / span * amplitude if span > 0 else image * 0.0
        heights = heights[::-1]  # image row 0 is the top (north) edge
    else:
        raise InputError(f"terrain.file: expected a .npy or .png file, got {path.name!r}")
    if heights.ndim != 2 or min(heights.shape) < 2:
        raise InputError(f"terrain.file: expected a 2-D grid of at least 2x2, got {heights.shape}")
    if not np.all(np.isfinite(heights)):
        raise InputError(f"terrain.file: {path.name} contains NaN or infinite heights")
    return heights


def make_height_grid(
    config: TerrainConfig, half_x: float, half_y: float, base_dir: str, rng: np.random.Generator
) -> HeightGrid | None:
    """The terrain's height grid, or None for a flat plane."""
    if config.type == "flat":
        return None
    if config.type == "fractal":
        cols = int(round(2 * half_x / config.resolution)) + 1
        rows = int(round(2 * half_y / config.resolution)) + 1
        heights = fractal_heights(rows, cols, config.amplitude, config.roughness, rng)
    else:
        path = Path(config.file)
        if not path.is_absolute():
            path = Path(base_dir) / path
        heights = load_height_file(path, config.amplitude)
    return HeightGrid(heights=heights, half_x=half_x, half_y=half_y)


def flat_height_grid(half_x: float, half_y: float, resolution: float) -> HeightGrid:
    """A zero-height grid of `resolution` m cells: a flat world that can be carved."""
    cols = int(round(2 * half_x / resolution)) + 1
    rows = int(round(2 * half_y / resolution)) + 1
    return HeightGrid(heights=np.zeros((rows, cols)), half_x=half_x, half_y=half_y)


def inside_rectangle(
    x: np.ndarray,
    y: np.ndarray,
    centre: tuple[float, float],
    yaw: float,
    length: float,
    width: float,
) -> np.ndarray:
    """Bool mask of the points (x, y) m (any broadcastable shapes) inside the rectangle of
    `length` (along `yaw`, rad from +x) by `width` m centred on `centre` (local ENU)."""
    dx, dy = np.asarray(x, dtype=float) - centre[0], np.asarray(y, dtype=float) - centre[1]
    cos, sin = np.cos(yaw), np.sin(yaw)
    along, across = cos * dx + sin * dy, -sin * dx + cos * dy
    return (np.abs(along) <= length / 2.0) & (np.abs(across) <= width / 2.0)


def carve_ditch(
    grid: HeightGrid,
    centre: tuple[float, float],
    yaw: float,
    length: float,
    width: float,
    depth: float,
) -> HeightGrid:
    """A copy of `grid` with every grid point inside the rectangle lowered by `depth` m.

    The walls are as steep as the grid allows: the drop happens between one grid point and the
    next (one cell), so the bilinear surface MuJoCo collides with falls within a cell.
    """
    rows, cols = grid.shape
    x = np.linspace(-grid.half_x, grid.half_x, cols)[None, :]
    y = np.linspace(-grid.half_y, grid.half_y, rows)[:, None]
    inside = inside_rectangle(x, y, centre, yaw, length, width)
    return HeightGrid(heights=grid.heights - depth * inside, half_x=grid.half_x, half_y=grid.half_y)


def carve_ditches(
    grid: HeightGrid, ditches: list[tuple[float, float, float, tuple[float, float, float]]]
) -> HeightGrid:
    """`grid` with each ditch (x m, y m, yaw rad, [length, width, depth] m) carved in."""
    for x, y, yaw, (length, width, depth) in ditches:
        grid = carve_ditch(grid, (x, y), yaw, length, width, depth)
    return grid
