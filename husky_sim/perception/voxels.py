"""Voxelisation of LiDAR clouds: integer voxel coordinates, the point->voxel map, voxel features.

A point at sensor-frame position p (metres) falls into the voxel with integer coordinates
floor(p / voxel_size). Voxels are listed in lexicographic (x, y, z) order, so the same cloud always
gives the same voxel list, and every point keeps the index of its voxel for slicing per-voxel
results back to points (`devoxelize`).

Features per voxel (float32, one row per voxel):
    "occupancy"          1.0 for every occupied voxel (TeNeXt's all-ones input)
    "occupancy_height"   1.0 and the mean z of the voxel's points (metres, sensor frame)
    "occupancy_offsets"  1.0, the mean offset of the voxel's points from its centre (x, y, z,
                         in voxel edges: -0.5 .. 0.5) and their z spread (standard deviation,
                         in voxel edges): the geometry inside a voxel (a curb's edge, a slope's
                         tilt), independent of where the sensor is mounted
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from husky_sim.errors import InputError

FEATURE_CHOICES: tuple[str, ...] = ("occupancy", "occupancy_height", "occupancy_offsets")
FEATURE_CHANNELS: dict[str, int] = {"occupancy": 1, "occupancy_height": 2, "occupancy_offsets": 5}

# Voxel coordinates are shifted by this before packing three of them into one int64 key; it
# covers +-1e6 voxels (200 km at 0.2 m), far beyond any LiDAR range.
_KEY_OFFSET = 1 << 20
_KEY_BITS = 21


@dataclass(frozen=True)
class Voxelization:
    """One voxelised cloud.

    coordinates:    int32 (M, 3) voxel indices floor(xyz / voxel_size), sensor frame, sorted
    point_to_voxel: int64 (N,) row of `coordinates` each input point fell into
    point_counts:   int64 (M,) number of points per voxel
    features:       float32 (M, C) per-voxel input features (see module docstring)
    voxel_size:     voxel edge length, m
    point_offsets:  float32 (N, 3) each point's offset from its voxel's centre, in voxel
                    edges (-0.5 .. 0.5), or None when not asked for
    """

    coordinates: np.ndarray
    point_to_voxel: np.ndarray
    point_counts: np.ndarray
    features: np.ndarray
    voxel_size: float
    point_offsets: np.ndarray | None = None

    @property
    def voxel_count(self) -> int:
        return int(self.coordinates.shape[0])

    @property
    def point_count(self) -> int:
        return int(self.point_to_voxel.shape[0])


def points_xyz(points: np.ndarray) -> np.ndarray:
    """The (N, 3) float32 xyz of a cloud given as a structured array (fields x, y, z) or (N, 3).

    Raises InputError for any other shape or a structured array without x, y, z.
    """
    points = np.asarray(points)
    if points.dtype.names is not None:
        missing = [name for name in ("x", "y", "z") if name not in points.dtype.names]
        if missing:
            raise InputError(f"points: structured array lacks field(s) {', '.join(missing)}")
        return (
            np.stack([points["x"], points["y"], points["z"]], axis=-1)
            .astype(np.float32, copy=False)
            .reshape(-1, 3)
        )
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"points: expected shape (N, 3), got {tuple(points.shape)}")
    return points.astype(np.float32, copy=False)


def pack_keys(coordinates: np.ndarray) -> np.ndarray:
    """One int64 key per (M, 3) integer coordinate row, monotone in lexicographic (x, y, z)."""
    shifted = coordinates.astype(np.int64) + _KEY_OFFSET
    return (shifted[:, 0] << (2 * _KEY_BITS)) | (shifted[:, 1] << _KEY_BITS) | shifted[:, 2]


def unpack_keys(keys: np.ndarray) -> np.ndarray:
    """Inverse of `pack_keys`: (M, 3) int32 coordinates."""
    mask = (1 << _KEY_BITS) - 1
    columns = (keys >> (2 * _KEY_BITS), (keys >> _KEY_BITS) & mask, keys & mask)
    return (np.stack(columns, axis=-1) - _KEY_OFFSET).astype(np.int32)


def voxelize(
    points: np.ndarray,
    voxel_size: float = 0.2,
    features: str = "occupancy",
    point_offsets: bool = False,
) -> Voxelization:
    """Voxelise a cloud (structured array or (N, 3) xyz, metres, sensor frame); with
    `point_offsets`, also each point's offset inside its voxel (Voxelization.point_offsets).

    Non-finite points are an InputError (the caller drops and counts them first). An empty cloud
    gives zero voxels.
    """
    if features not in FEATURE_CHOICES:
        raise InputError(
            f"features: expected one of {', '.join(FEATURE_CHOICES)}, got {features!r}"
        )
    if not voxel_size > 0:
        raise InputError(f"voxel_size: expected a positive number, got {voxel_size}")
    xyz = points_xyz(points)
    if not np.isfinite(xyz).all():
        bad = int((~np.isfinite(xyz).all(axis=1)).sum())
        raise InputError(f"points: {bad} point(s) with NaN or infinite coordinates")
    # Axis-major (3, N): numpy's per-axis reductions and shifts are several times faster on
    # contiguous rows than on the columns of an (N, 3) array (measured).
    scaled = np.ascontiguousarray(xyz.T)
    scaled /= np.float32(voxel_size)
    axes = np.floor(scaled, out=scaled).astype(np.int64)
    low, high = axes.min(axis=1, initial=0), axes.max(axis=1, initial=0)
    if max(-int(low.min()), int(high.max())) >= _KEY_OFFSET:
        raise InputError(f"points: coordinate beyond {_KEY_OFFSET * voxel_size:.0f} m")
    coordinates, point_to_voxel, point_counts = group_voxels(axes)
    columns = [np.ones(coordinates.shape[0], dtype=np.float32)]
    offsets = None
    if point_offsets:
        # Points are stored relative to their voxels' centres, in voxel edges.
        inside = xyz / np.float32(voxel_size) - axes.T.astype(np.float32)
        offsets = np.ascontiguousarray(inside - np.float32(0.5), dtype=np.float32)
    if features == "occupancy_height":
        height_sum = np.bincount(point_to_voxel, weights=xyz[:, 2], minlength=len(coordinates))
        columns.append((height_sum / np.maximum(point_counts, 1)).astype(np.float32))
    elif features == "occupancy_offsets":
        columns.extend(_offset_features(xyz, voxel_size, coordinates, point_to_voxel, point_counts))
    return Voxelization(
        coordinates=coordinates,
        point_to_voxel=point_to_voxel,
        point_counts=point_counts,
        features=np.stack(columns, axis=-1),
        voxel_size=float(voxel_size),
        point_offsets=offsets,
    )


def _offset_features(
    xyz: np.ndarray,
    voxel_size: float,
    coordinates: np.ndarray,
    point_to_voxel: np.ndarray,
    point_counts: np.ndarray,
) -> list[np.ndarray]:
    """Per voxel: the mean offset of its points from its centre along x, y, z, and the
    standard deviation of their z, all in voxel edges (float32 columns)."""
    count = len(coordinates)
    inverse = 1.0 / np.maximum(point_counts, 1)
    # Offsets of each point from its own voxel's lower corner, in voxel edges (0 .. 1).
    local = xyz.astype(np.float64) / voxel_size - coordinates[point_to_voxel]
    columns = []
    for axis in range(3):
        mean = np.bincount(point_to_voxel, weights=local[:, axis], minlength=count) * inverse
        columns.append((mean - 0.5).astype(np.float32))
    square = np.bincount(point_to_voxel, weights=local[:, 2] ** 2, minlength=count) * inverse
    variance = np.maximum(square - (columns[2].astype(np.float64) + 0.5) ** 2, 0.0)
    columns.append(np.sqrt(variance).astype(np.float32))
    return columns


def group_voxels(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique voxels of N points given as axis-major (3, N) int64 voxel indices, in
    lexicographic (x, y, z) order: coordinates int32 (M, 3), point_to_voxel int64 (N,) and
    point_counts int64 (M,).

    Each point's key relative to the cloud's bounding box, with the point's index in the low
    bits, fits one int64 for any scan (the bits of the three spans plus those of N, up to 63):
    one value sort of those (numpy's SIMD sort) replaces an argsort of the keys, measured 2-3x
    faster at 120k points. A wider cloud falls back to the argsort; both give the same result.
    """
    count = axes.shape[1]
    if count == 0:
        empty = np.zeros(0, dtype=np.int64)
        return np.zeros((0, 3), dtype=np.int32), empty, empty
    shifted = axes - axes.min(axis=1, keepdims=True)
    axis_bits = [int(span).bit_length() for span in shifted.max(axis=1)]
    index_bits = max(count - 1, 1).bit_length()
    if sum(axis_bits) + index_bits <= 63:
        keys = (shifted[0] << (axis_bits[1] + axis_bits[2])) | (shifted[1] << axis_bits[2])
        keys |= shifted[2]
        keys <<= index_bits
        keys |= np.arange(count, dtype=np.int64)
        keys.sort()
        order = keys & ((1 << index_bits) - 1)
        ordered = keys >> index_bits
    else:
        keys = pack_keys(axes.T)
        order = np.argsort(keys)
        ordered = keys[order]
    changes = ordered[1:] != ordered[:-1]
    starts = np.flatnonzero(np.append(True, changes))
    point_counts = np.diff(np.append(starts, count))
    point_to_voxel = np.empty(count, dtype=np.int64)
    point_to_voxel[order] = np.cumsum(np.append(False, changes))
    coordinates = np.ascontiguousarray(axes[:, order[starts]].T, dtype=np.int32)
    return coordinates, point_to_voxel, point_counts


def voxel_centres(coordinates: np.ndarray, voxel_size: float) -> np.ndarray:
    """Sensor-frame centres (metres, float32 (M, 3)) of integer voxel coordinates."""
    return ((coordinates.astype(np.float64) + 0.5) * voxel_size).astype(np.float32)


def devoxelize(voxel_values: np.ndarray, point_to_voxel: np.ndarray) -> np.ndarray:
    """Per-point values from per-voxel values: every point takes the value of its voxel."""
    return np.asarray(voxel_values)[point_to_voxel]


def batch_coordinates(voxelizations: list[Voxelization]) -> tuple[np.ndarray, np.ndarray]:
    """Stack several voxelised clouds for one network pass.

    Returns int64 (sum M, 4) coordinates with the batch index in column 0 and float32
    (sum M, C) features. Each cloud's voxels stay contiguous and in order, so the point map of
    cloud b is `point_to_voxel + sum(voxel_count of clouds before b)`.
    """
    if not voxelizations:
        raise InputError("voxelizations: expected at least one cloud, got none")
    channels = {v.features.shape[1] for v in voxelizations}
    if len(channels) != 1:
        raise InputError(f"voxelizations: mixed feature channel counts {sorted(channels)}")
    coordinates = [
        np.concatenate(
            [np.full((v.voxel_count, 1), index, dtype=np.int64), v.coordinates.astype(np.int64)],
            axis=1,
        )
        for index, v in enumerate(voxelizations)
    ]
    features = [v.features for v in voxelizations]
    return np.concatenate(coordinates, axis=0), np.concatenate(features, axis=0)
