"""Kernel maps of sparse convolutions: which input voxel each output voxel reads per offset.

Coordinates (batch, x, y, z) are packed into int64 keys whose order is lexicographic, sorted, and
looked up with searchsorted (numpy's: measured faster than torch's at scan sizes on 2 cores; the
arrays are handed to torch without copies). A `CoordinateManager` holds the coordinate set of
every stride level (level l = stride 2^l, created by the first downsampling of level l - 1) and
builds each kernel map once, so every layer at a stride reuses it within a forward pass.

A `KernelMap` is a neighbour table (output_count, K): the input row read at each of the K = k^3
offsets (C order over x, y, z), or `input_count` where that neighbour is inactive.
"""

from __future__ import annotations

import numpy as np
import torch

# Key packing: 18 bits per spatial axis (coordinates within +-2^17 voxels), batch above them.
_AXIS_BITS = 18
_AXIS_OFFSET = 1 << (_AXIS_BITS - 1)
_AXIS_MASK = (1 << _AXIS_BITS) - 1
_MAX_BATCH = 1 << (63 - 3 * _AXIS_BITS)
_COORDINATE_MARGIN = 64  # room for kernel offsets at every level


def pack_keys(coordinates: np.ndarray) -> np.ndarray:
    """int64 keys of (N, 4) (batch, x, y, z) coordinates, monotone in lexicographic order."""
    coordinates = np.asarray(coordinates, dtype=np.int64)
    shifted = coordinates[:, 1:] + _AXIS_OFFSET
    return (
        (coordinates[:, 0] << (3 * _AXIS_BITS))
        | (shifted[:, 0] << (2 * _AXIS_BITS))
        | (shifted[:, 1] << _AXIS_BITS)
        | shifted[:, 2]
    )


def unpack_keys(keys: np.ndarray) -> np.ndarray:
    """(N, 4) int64 coordinates of packed keys (inverse of `pack_keys`)."""
    keys = np.asarray(keys, dtype=np.int64)
    return np.stack(
        (
            keys >> (3 * _AXIS_BITS),
            ((keys >> (2 * _AXIS_BITS)) & _AXIS_MASK) - _AXIS_OFFSET,
            ((keys >> _AXIS_BITS) & _AXIS_MASK) - _AXIS_OFFSET,
            (keys & _AXIS_MASK) - _AXIS_OFFSET,
        ),
        axis=1,
    )


def _shift(dx: int, dy: int, dz: int) -> int:
    """Key difference of a spatial offset (valid while no axis leaves its field)."""
    return (dx << (2 * _AXIS_BITS)) + (dy << _AXIS_BITS) + dz


_SPATIAL_MASK = (1 << (3 * _AXIS_BITS)) - 1
_HALF_FIELDS = sum(((1 << (_AXIS_BITS - 1)) - 1) << (axis * _AXIS_BITS) for axis in range(3))
_HALF_OFFSET = sum((_AXIS_OFFSET >> 1) << (axis * _AXIS_BITS) for axis in range(3))


def parent_keys(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Keys of the stride-2 parents floor(coordinate / 2) of packed keys, and each key's parity
    offset (x % 2) * 4 + (y % 2) * 2 + z % 2, computed on the keys themselves.

    A field holds c + 2^17; floor(c / 2) + 2^17 = (field >> 1) + 2^16, so one shift, one mask
    and one add give all three axes (measured ~8x faster than through the coordinates); the
    parity of a field is the parity of c.
    """
    spatial = keys & _SPATIAL_MASK
    parents = (keys - spatial) | (((spatial >> 1) & _HALF_FIELDS) + _HALF_OFFSET)
    parity = ((keys >> (2 * _AXIS_BITS)) & 1) << 2
    parity |= ((keys >> _AXIS_BITS) & 1) << 1
    parity |= keys & 1
    return parents, parity


class KernelMap:
    """Which input row each output row reads at each kernel offset, as a neighbour table.

    table: int64 (output_count, K), K = k^3 offsets; entry = input row, or `input_count` where
        that neighbour is inactive (it then reads an appended zero row).
    identity_offset: the offset whose column is the identity (submanifold centre), or -1.

    The per-offset pair lists (`pairs()`), the transposed map and the single-source form are
    derived on first use and kept, so one map built per forward serves every layer.
    """

    def __init__(
        self,
        table: np.ndarray,
        input_count: int,
        identity_offset: int = -1,
        pair_count: int | None = None,
        single_source: np.ndarray | None = None,
    ) -> None:
        self._table = np.ascontiguousarray(table, dtype=np.int64)
        self.output_count = int(table.shape[0])
        self.volume = int(table.shape[1])
        self.input_count = int(input_count)
        self.identity_offset = identity_offset
        self._torch_table: torch.Tensor | None = None
        self._pairs: tuple[torch.Tensor, torch.Tensor, tuple[int, ...]] | None = None
        self._single = None if single_source is None else torch.from_numpy(single_source)
        self._single_checked = single_source is not None
        # Active (input, output, offset) triples, identity ones included.
        if pair_count is None:
            pair_count = int(np.count_nonzero(self._table != self.input_count))
        self.pair_count = pair_count

    def table(self) -> torch.Tensor:
        """The (output_count, K) neighbour table as a torch tensor (shared memory)."""
        if self._torch_table is None:
            self._torch_table = torch.from_numpy(self._table)
        return self._torch_table

    def pairs(self) -> tuple[torch.Tensor, torch.Tensor, tuple[int, ...]]:
        """(input rows, output rows, pairs per offset): all non-identity pairs, offset by offset."""
        if self._pairs is None:
            inputs, outputs, counts = [], [], []
            for offset in range(self.volume):
                if offset == self.identity_offset:
                    counts.append(0)
                    continue
                rows = np.flatnonzero(self._table[:, offset] != self.input_count)
                inputs.append(self._table[rows, offset])
                outputs.append(rows)
                counts.append(int(rows.shape[0]))
            empty = np.empty(0, dtype=np.int64)
            self._pairs = (
                torch.from_numpy(np.concatenate(inputs) if inputs else empty),
                torch.from_numpy(np.concatenate(outputs) if outputs else empty),
                tuple(counts),
            )
        return self._pairs

    def transposed(self) -> KernelMap:
        """The adjoint map: output and input swap roles, offsets keep their index."""
        table = np.full((self.input_count, self.volume), self.output_count, dtype=np.int64)
        rows, offsets = np.nonzero(self._table != self.input_count)
        table[self._table[rows, offsets], offsets] = rows
        return KernelMap(table, self.output_count, self.identity_offset, self.pair_count)

    def single_source(self) -> torch.Tensor | None:
        """Where every output row has exactly one active entry: input_row * K + offset per
        output row (int64 (output_count,)); None for any other map."""
        if not self._single_checked:
            self._single_checked = True
            # One pair per output row needs as many pairs as rows: checked first, for free.
            if self.identity_offset < 0 and self.pair_count == self.output_count:
                active = self._table != self.input_count
                if bool((active.sum(axis=1) == 1).all()):
                    offsets = np.argmax(active, axis=1)
                    rows = self._table[np.arange(self.output_count), offsets]
                    self._single = torch.from_numpy(rows * self.volume + offsets)
        return self._single


class _Level:
    """One coordinate set: its keys (row order), the keys sorted and the sorting permutation;
    the (N, 4) coordinates are unpacked from the keys on first use."""

    def __init__(self, keys: np.ndarray, coordinates: np.ndarray | None = None) -> None:
        self.keys = keys
        self._coordinates = coordinates
        self.size = int(keys.shape[0])
        self.sorter: np.ndarray | None = None
        self.sorted_keys = keys
        if self.size > 1 and not bool((keys[1:] > keys[:-1]).all()):
            self.sorter = np.argsort(keys, kind="stable")
            self.sorted_keys = keys[self.sorter]
            if bool((self.sorted_keys[1:] == self.sorted_keys[:-1]).any()):
                raise ValueError("coordinates: duplicate voxel coordinates")

    @property
    def coordinates(self) -> np.ndarray:
        if self._coordinates is None:
            self._coordinates = unpack_keys(self.keys)
        return self._coordinates

    def find(self, query: np.ndarray) -> np.ndarray:
        """Row (original order) of each query key, or `size` where the key is absent."""
        if self.size == 0:
            return np.full(query.shape[0], 0, dtype=np.int64)
        position = np.minimum(np.searchsorted(self.sorted_keys, query), self.size - 1)
        rows = position if self.sorter is None else self.sorter[position]
        return np.where(self.sorted_keys[position] == query, rows, self.size)

    def to_original(self, table: np.ndarray) -> np.ndarray:
        """A table indexed and filled in sorted order, re-expressed in original row order."""
        if self.sorter is None:
            return table
        extended = np.append(self.sorter, self.size)  # the absent marker maps to itself
        original = np.empty_like(table)
        original[self.sorter] = extended[table]
        return original


class CoordinateManager:
    """Coordinate sets per stride level (level l = stride 2^l) and their cached kernel maps.

    Built from the input coordinates; level l + 1 is created by the first downsampling of level
    l. One manager lives for one forward pass (it holds no parameters and no global state).
    Kernel maps are built in numpy (measured several times faster than torch for these index
    operations on a 2-core CPU) and handed to torch without copies.
    """

    def __init__(self, coordinates: torch.Tensor | np.ndarray) -> None:
        if isinstance(coordinates, torch.Tensor):
            coordinates = coordinates.detach().cpu().numpy()
        coordinates = np.ascontiguousarray(coordinates, dtype=np.int64)
        if coordinates.ndim != 2 or coordinates.shape[1] != 4:
            raise ValueError(f"coordinates: expected shape (N, 4), got {coordinates.shape}")
        if coordinates.size:
            limit = _AXIS_OFFSET - _COORDINATE_MARGIN
            if int(np.abs(coordinates[:, 1:]).max()) >= limit:
                raise ValueError(f"coordinates: spatial index beyond +-{limit}")
            if int(coordinates[:, 0].min()) < 0 or int(coordinates[:, 0].max()) >= _MAX_BATCH:
                raise ValueError(f"coordinates: batch index outside [0, {_MAX_BATCH})")
        self._levels = [_Level(pack_keys(coordinates), coordinates)]
        self._maps: dict[tuple[str, int, int], KernelMap] = {}

    def coordinates(self, level: int) -> torch.Tensor:
        """(N_level, 4) int64 coordinates of a level, in units of that level's voxels."""
        return torch.from_numpy(self._levels[level].coordinates)

    def size(self, level: int) -> int:
        return self._levels[level].size

    def submanifold_map(self, level: int, kernel_size: int) -> KernelMap:
        """Kernel map of a k^3 submanifold convolution at `level` (built once, then cached)."""
        key = ("submanifold", level, kernel_size)
        if key not in self._maps:
            self._maps[key] = _submanifold_map(self._levels[level], kernel_size)
        return self._maps[key]

    def downsample_map(self, level: int, kernel_size: int) -> KernelMap:
        """Kernel map of a k^3 stride-2 convolution from `level` to `level + 1`."""
        key = ("downsample", level, kernel_size)
        if key not in self._maps:
            self._build_downsample(level, kernel_size)
        return self._maps[key]

    def _build_downsample(self, level: int, kernel_size: int) -> None:
        fine = self._levels[level]
        parents, parity = parent_keys(fine.keys)
        if len(self._levels) == level + 1:
            coarse_keys = np.sort(parents)  # sort + dedupe: faster than np.unique here
            if coarse_keys.size:
                coarse_keys = coarse_keys[np.append(True, coarse_keys[1:] != coarse_keys[:-1])]
            self._levels.append(_Level(coarse_keys))
        coarse = self._levels[level + 1]
        if kernel_size == 2:
            down, up = _parity_maps(fine, coarse, parents, parity)
            self._maps[("downsample", level, kernel_size)] = down
            self._maps[("upsample", level, kernel_size)] = up
        else:
            self._maps[("downsample", level, kernel_size)] = _strided_map(fine, coarse, kernel_size)

    def upsample_map(self, level: int, kernel_size: int) -> KernelMap:
        """The downsampling map from `level` to `level + 1`, transposed (cached separately)."""
        key = ("upsample", level, kernel_size)
        if key not in self._maps:
            self._maps[key] = self.downsample_map(level, kernel_size).transposed()
        return self._maps[key]


def _submanifold_map(level: _Level, kernel_size: int) -> KernelMap:
    """Table entry (c, d) = row of the voxel at c + d, for every offset d of a k^3 kernel.

    Only offsets before the centre are searched: the voxel at c + d sees c at offset -d. Keys
    sorted by (batch, x, y, z) keep each (x, y) column's z-run contiguous, so one searchsorted per
    (dx, dy) finds every dz by stepping from the insertion position.
    """
    if kernel_size % 2 != 1:
        raise ValueError(
            f"kernel_size: submanifold convolution needs an odd size, got {kernel_size}"
        )
    radius, volume, size = kernel_size // 2, kernel_size**3, level.size
    keys = level.sorted_keys
    # Sentinels at both ends let candidates run from -1 to size without bounds checks.
    padded = np.concatenate([[-1], keys, [np.iinfo(np.int64).max]])
    rows = np.arange(size, dtype=np.int64)
    table = np.full((size, volume), size, dtype=np.int64)
    table[:, volume // 2] = rows
    pair_count = size
    for dx in range(-radius, 1):
        for dy in range(-radius, radius + 1 if dx < 0 else 1):
            column = keys + _shift(dx, dy, 0)
            start = rows if (dx, dy) == (0, 0) else np.searchsorted(keys, column)
            walks = [(-1, start - 1)] if (dx, dy) == (0, 0) else [(-1, start - 1), (1, start)]
            for direction, candidate in walks:
                for dz in range(0 if direction > 0 else -1, direction * (radius + 1), direction):
                    present = padded[candidate + 1] == column + dz
                    found = np.flatnonzero(present)
                    neighbours = candidate[found]
                    index = ((dx + radius) * kernel_size + dy + radius) * kernel_size + dz + radius
                    table[found, index] = neighbours
                    table[neighbours, volume - 1 - index] = found
                    pair_count += 2 * found.shape[0]
                    candidate = candidate + direction * present
    return KernelMap(level.to_original(table), size, volume // 2, pair_count)


def _parity_maps(
    fine: _Level, coarse: _Level, parents: np.ndarray, offsets: np.ndarray
) -> tuple[KernelMap, KernelMap]:
    """Kernel 2, stride 2: every fine voxel feeds exactly one coarse voxel, at offset = parity.

    `parents`: the parent key of each fine row; `offsets`: its parity offset (`parent_keys`).
    Returns the downsampling map and its transpose (one parent per fine voxel: single source).
    """
    parent_rows = coarse.find(parents)
    table = np.full((coarse.size, 8), fine.size, dtype=np.int64)
    table[parent_rows, offsets] = np.arange(fine.size)
    down = KernelMap(table, fine.size, pair_count=fine.size)
    up_table = np.full((fine.size, 8), coarse.size, dtype=np.int64)
    up_table[np.arange(fine.size), offsets] = parent_rows
    single = parent_rows * 8 + offsets
    return down, KernelMap(up_table, coarse.size, pair_count=fine.size, single_source=single)


def _strided_map(fine: _Level, coarse: _Level, kernel_size: int) -> KernelMap:
    """Kernel k, stride 2, padding (k - 1) // 2: coarse o reads fine 2 o + j - padding."""
    padding = (kernel_size - 1) // 2
    base = coarse.coordinates.copy()
    base[:, 1:] *= 2
    base_keys = pack_keys(base)
    columns = []
    for jx in range(kernel_size):
        for jy in range(kernel_size):
            for jz in range(kernel_size):
                query = base_keys + _shift(jx - padding, jy - padding, jz - padding)
                columns.append(fine.find(query))
    return KernelMap(np.stack(columns, axis=1), fine.size)
