"""Sparse 3D convolution in pure PyTorch: the sparse tensor and the convolution modules.

A `SparseTensor` is a set of active voxels (int64 coordinates batch, x, y, z at one stride level)
with one feature row each. Convolutions only ever read and write active voxels:

- `SubmanifoldConv3d` (k^3, odd k): output sites = input sites. Equals a dense
  `conv3d(padding=k // 2)` on a zero-filled grid, read at the active sites.
- `DownsampleConv3d` (k^3, stride 2): output sites = unique(floor(coordinate / 2)). Equals a dense
  `conv3d(stride=2, padding=(k - 1) // 2)` read at those sites.
- `TransposedConv3d` (k^3, stride 2): the adjoint of the downsampling map, writing onto the finer
  coordinate set the downsampling came from (MinkowskiEngine's transposed convolution).

The kernel maps come from `kernel_maps.CoordinateManager`, shared by every tensor derived from one
input and built once per stride level and kernel size. `apply_kernel_map` evaluates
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

from husky_sim.perception.kernel_maps import (
    CoordinateManager,
    KernelMap,
    pack_keys,
    unpack_keys,
)

__all__ = [
    "METHODS",
    "CoordinateManager",
    "DownsampleConv3d",
    "KernelMap",
    "SparseTensor",
    "SubmanifoldConv3d",
    "TransposedConv3d",
    "apply_kernel_map",
    "gather_rows",
    "pack_keys",
    "unpack_keys",
]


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
    faster than torch.index_select for these many small rows; the values are identical. The
    rows are valid by construction, so take's mode "wrap" (no out-of-range error path; same
    result for valid rows) is used: measured 10-20% faster than the default "raise"."""
    if features.requires_grad or features.device.type != "cpu" or rows.device.type != "cpu":
        return features.index_select(0, rows)
    return torch.from_numpy(np.take(features.numpy(), rows.numpy(), axis=0, mode="wrap"))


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
