"""Sparse 3D convolution in pure PyTorch: coordinates, cached kernel maps, conv modules.

A `SparseTensor` is a set of active voxels (int64 coordinates batch, x, y, z at one stride level)
with one feature row each. Convolutions only ever read and write active voxels:

- `SubmanifoldConv3d` (k^3, odd k): output sites = input sites. Equals a dense
  `conv3d(padding=k // 2)` on a zero-filled grid, read at the active sites.
- `DownsampleConv3d` (k^3, stride 2): output sites = unique(floor(coordinate / 2)). Equals a dense
  `conv3d(stride=2, padding=(k - 1) // 2)` read at those sites.
- `TransposedConv3d` (k^3, stride 2): the adjoint of the downsampling map, writing onto the finer
  coordinate set the downsampling came from (MinkowskiEngine's transposed convolution).

Kernel maps (for each output row and kernel offset, the input row it reads) come from packing
coordinates into int64 keys, sorted, and searchsorted (numpy's: measured faster than torch's for
these sizes on 2 cores; the arrays are shared with torch without copies). The `CoordinateManager`
behind all tensors derived from one input builds each coordinate set and kernel map once per
forward pass; every layer at that stride reuses it. `apply_kernel_map` then evaluates
gather -> matmul either per offset with `index_add` ("pairs") or as one neighbour-table GEMM
("table"); all index operations are deterministic on CPU, forward and backward.

Weight layout: (K, C_in, C_out), K = k^3 offsets in C order over (x, y, z); offset j of a
submanifold conv reads the input at (coordinate + j - k // 2), as cross-correlation does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


class KernelMap:
    """Which input row each output row reads at each kernel offset, as a neighbour table.

    table: int64 (output_count, K), K = k^3 offsets; entry = input row, or `input_count` where
        that neighbour is inactive (it then reads an appended zero row).
    identity_offset: the offset whose column is the identity (submanifold centre), or -1.

    The per-offset pair lists (`pairs()`), the transposed map and the single-source form are
    derived on first use and kept, so one map built per forward serves every layer.
    """

    def __init__(self, table: np.ndarray, input_count: int, identity_offset: int = -1) -> None:
        self._table = np.ascontiguousarray(table, dtype=np.int64)
        self.output_count = int(table.shape[0])
        self.volume = int(table.shape[1])
        self.input_count = int(input_count)
        self.identity_offset = identity_offset
        self._torch_table: torch.Tensor | None = None
        self._pairs: tuple[torch.Tensor, torch.Tensor, tuple[int, ...]] | None = None
        self._single: torch.Tensor | None = None
        self._single_checked = False
        # Active (input, output, offset) triples, identity ones included.
        self.pair_count = int(np.count_nonzero(self._table != self.input_count))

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
        return KernelMap(table, self.output_count, self.identity_offset)

    def single_source(self) -> torch.Tensor | None:
        """Where every output row has exactly one active entry: input_row * K + offset per
        output row (int64 (output_count,)); None for any other map."""
        if not self._single_checked:
            self._single_checked = True
            active = self._table != self.input_count
            if self.identity_offset < 0 and bool((active.sum(axis=1) == 1).all()):
                offsets = np.argmax(active, axis=1)
                rows = self._table[np.arange(self.output_count), offsets]
                self._single = torch.from_numpy(rows * self.volume + offsets)
        return self._single


class _Level:
    """One coordinate set: (N, 4) coordinates, their keys sorted, and the sorting permutation."""

    def __init__(self, coordinates: np.ndarray, keys: np.ndarray) -> None:
        self.coordinates = coordinates
        self.size = int(keys.shape[0])
        self.sorter: np.ndarray | None = None
        self.sorted_keys = keys
        if self.size > 1 and not bool((keys[1:] > keys[:-1]).all()):
            self.sorter = np.argsort(keys, kind="stable")
            self.sorted_keys = keys[self.sorter]
            if bool((self.sorted_keys[1:] == self.sorted_keys[:-1]).any()):
                raise ValueError("coordinates: duplicate voxel coordinates")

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
        self._levels = [_Level(coordinates, pack_keys(coordinates))]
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
            fine = self._levels[level]
            parents = fine.coordinates.copy()
            parents[:, 1:] >>= 1  # arithmetic shift: floor(coordinate / 2), negatives included
            parent_keys = pack_keys(parents)
            if len(self._levels) == level + 1:
                coarse_keys = np.sort(parent_keys)  # sort + dedupe: faster than np.unique here
                if coarse_keys.size:
                    coarse_keys = coarse_keys[np.append(True, coarse_keys[1:] != coarse_keys[:-1])]
                self._levels.append(_Level(unpack_keys(coarse_keys), coarse_keys))
            coarse = self._levels[level + 1]
            if kernel_size == 2:
                self._maps[key] = _parity_map(fine, coarse, parents, parent_keys)
            else:
                self._maps[key] = _strided_map(fine, coarse, kernel_size)
        return self._maps[key]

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
                    candidate = candidate + direction * present
    return KernelMap(level.to_original(table), size, identity_offset=volume // 2)


def _parity_map(
    fine: _Level, coarse: _Level, parents: np.ndarray, parent_keys: np.ndarray
) -> KernelMap:
    """Kernel 2, stride 2: every fine voxel feeds exactly one coarse voxel, at offset = parity."""
    parity = fine.coordinates[:, 1:] - 2 * parents[:, 1:]
    offsets = parity[:, 0] * 4 + parity[:, 1] * 2 + parity[:, 2]
    table = np.full((coarse.size, 8), fine.size, dtype=np.int64)
    table[coarse.find(parent_keys), offsets] = np.arange(fine.size)
    return KernelMap(table, fine.size)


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


@dataclass(frozen=True, eq=False)
class SparseTensor:
    """Active voxels at one stride level: features (N, C) rows aligned with the coordinates."""

    features: torch.Tensor
    manager: CoordinateManager
    level: int = 0

    @classmethod
    def from_coordinates(cls, coordinates: torch.Tensor, features: torch.Tensor) -> SparseTensor:
        """A level-0 tensor from (N, 4) int (batch, x, y, z) coordinates and (N, C) features."""
        manager = CoordinateManager(coordinates)
        if features.ndim != 2 or features.shape[0] != manager.size(0):
            raise ValueError(
                f"features: expected shape ({manager.size(0)}, C), got {tuple(features.shape)}"
            )
        return cls(features, manager, 0)

    @property
    def coordinates(self) -> torch.Tensor:
        return self.manager.coordinates(self.level)

    @property
    def stride(self) -> int:
        return 1 << self.level

    def with_features(self, features: torch.Tensor) -> SparseTensor:
        """The same voxels carrying new features (same row order)."""
        return SparseTensor(features, self.manager, self.level)


METHODS: tuple[str, ...] = ("auto", "pairs", "table", "single")


def gather_rows(features: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """features[rows] along dim 0. Without autograd on CPU it runs as numpy.take, measured 2-4x
    faster than torch.index_select for these many small rows; the values are identical."""
    if features.requires_grad or features.device.type != "cpu" or rows.device.type != "cpu":
        return features.index_select(0, rows)
    return torch.from_numpy(np.take(features.numpy(), rows.numpy(), axis=0))


def apply_kernel_map(
    features: torch.Tensor, weight: torch.Tensor, kernel_map: KernelMap, method: str = "auto"
) -> torch.Tensor:
    """Output rows = sum over active (input i, output o, offset k) of features[i] @ weight[k].

    Three equivalent evaluations (equal up to float rounding):
    - "pairs":  per offset gather -> matmul, then one index_add into the outputs;
    - "table":  gather the (output, K) neighbour table (zero row where inactive) -> one GEMM
      (implicit GEMM: no scatter, three torch calls whatever K is);
    - "single": maps where each output has one pair (kernel-2 transposed convolution): one GEMM
      of the inputs against all K weights, then one gather of the needed (row, offset) products.
    "auto" takes "single" where it applies, else "table" unless the table would hold more than
    8 times the active pairs (measured: per-call overhead dominates at scan sizes on 2 cores).
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    in_channels, out_channels = weight.shape[1], weight.shape[2]
    if kernel_map.output_count == 0:
        return features.new_zeros((0, out_channels))
    single = kernel_map.single_source() if method in ("auto", "single") else None
    if method == "single" and single is None:
        raise ValueError("method: 'single' needs a map with exactly one pair per output row")
    if single is not None:
        products = features @ weight.permute(1, 0, 2).reshape(in_channels, -1)
        return gather_rows(products.view(-1, out_channels), single)
    if method == "auto":
        sparse = kernel_map.output_count * kernel_map.volume > 8 * kernel_map.pair_count
        method = "pairs" if sparse else "table"
    if method == "table":
        padded = torch.cat([features, features.new_zeros((1, in_channels))])
        gathered = gather_rows(padded, kernel_map.table().view(-1))
        gathered = gathered.view(kernel_map.output_count, kernel_map.volume * in_channels)
        return gathered @ weight.reshape(kernel_map.volume * in_channels, out_channels)
    if kernel_map.identity_offset >= 0:
        output = features @ weight[kernel_map.identity_offset]
    else:
        output = features.new_zeros((kernel_map.output_count, out_channels))
    input_rows, output_rows, counts = kernel_map.pairs()
    if input_rows.numel() == 0:
        return output
    gathered = gather_rows(features, input_rows).split(counts)
    products = [part @ weight[index] for index, part in enumerate(gathered) if part.shape[0] > 0]
    return output.index_add(0, output_rows, torch.cat(products))


class _SparseConvolution(torch.nn.Module):
    """Shared parameters of the sparse convolutions: weight (k^3, C_in, C_out), optional bias."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int,
        bias: bool,
        generator: torch.Generator | None,
    ) -> None:
        super().__init__()
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.kernel_size = kernel_size
        volume = kernel_size**3
        self.weight = torch.nn.Parameter(torch.empty(volume, in_channels, out_channels))
        self.bias = torch.nn.Parameter(torch.empty(out_channels)) if bias else None
        self.method = "auto"  # how apply_kernel_map evaluates; not a parameter
        self.reset_parameters(generator)

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """Uniform in +-1/sqrt(fan_in) (PyTorch's conv default) drawn from `generator`.

        Without a generator a fresh one seeded 0 is used: the global RNG is never touched.
        """
        if generator is None:
            generator = torch.Generator().manual_seed(0)
        bound = 1.0 / math.sqrt(self.in_channels * self.weight.shape[0])
        with torch.no_grad():
            self.weight.uniform_(-bound, bound, generator=generator)
            if self.bias is not None:
                self.bias.zero_()

    def _finish(self, output: torch.Tensor) -> torch.Tensor:
        return output if self.bias is None else output + self.bias

    def extra_repr(self) -> str:
        return f"{self.in_channels}, {self.out_channels}, kernel_size={self.kernel_size}"


class SubmanifoldConv3d(_SparseConvolution):
    """k^3 convolution (odd k) whose output sites are exactly its input sites."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int = 3,
        bias: bool = False,
        generator: torch.Generator | None = None,
    ) -> None:
        if kernel_size % 2 != 1:
            raise ValueError(f"kernel_size: expected an odd size, got {kernel_size}")
        super().__init__(in_channels, out_channels, kernel_size, bias, generator)

    def forward(self, tensor: SparseTensor) -> SparseTensor:
        kernel_map = tensor.manager.submanifold_map(tensor.level, self.kernel_size)
        output = apply_kernel_map(tensor.features, self.weight, kernel_map, self.method)
        return tensor.with_features(self._finish(output))


class DownsampleConv3d(_SparseConvolution):
    """k^3 stride-2 convolution onto the coarser coordinate set unique(floor(coordinate / 2))."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int = 2,
        bias: bool = False,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__(in_channels, out_channels, kernel_size, bias, generator)

    def forward(self, tensor: SparseTensor) -> SparseTensor:
        kernel_map = tensor.manager.downsample_map(tensor.level, self.kernel_size)
        output = apply_kernel_map(tensor.features, self.weight, kernel_map, self.method)
        return SparseTensor(self._finish(output), tensor.manager, tensor.level + 1)


class TransposedConv3d(_SparseConvolution):
    """k^3 stride-2 transposed convolution back onto the finer coordinate set (level - 1).

    Equals a dense `conv_transpose3d(stride=2, padding=(k - 1) // 2)` read at the finer sites.
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int = 2,
        bias: bool = False,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__(in_channels, out_channels, kernel_size, bias, generator)

    def forward(self, tensor: SparseTensor) -> SparseTensor:
        if tensor.level == 0:
            raise ValueError("tensor: cannot upsample below level 0")
        fine = tensor.level - 1
        kernel_map = tensor.manager.upsample_map(fine, self.kernel_size)
        output = apply_kernel_map(tensor.features, self.weight, kernel_map, self.method)
        return SparseTensor(self._finish(output), tensor.manager, fine)
