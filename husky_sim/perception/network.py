"""TeNeXt-like sparse encoder-decoder that scores every LiDAR point as traversable or not.

After ARVCUMH/te-next (`model/tenext.py`), scaled for a CPU: a submanifold stem convolution, four
stride-2 encoder stages, ConvNeXt-inspired residual blocks

    linear + LayerNorm -> k^3 submanifold conv -> linear + LayerNorm -> GELU, plus the shortcut

(the convolution runs on channels / bottleneck_divisor, as TeNeXt's planes / 4), a decoder of
stride-2 transposed convolutions with skip connections from the encoder, and a per-voxel linear
head whose sigmoid is the traversable probability, sliced back to the points; or (`point_head`)
a two-layer head per point on its voxel's feature and its own offset inside the voxel.

Differences from TeNeXt, all configurable: 3^3 instead of 7^3 kernels, 16-128 instead of 32-256
channels, skips at every stride instead of strides 8 and 4 only, and skips added instead of
concatenated (`skip_mode`; concatenation needs a projection shortcut in every decoder block,
measured ~10% slower). No stochastic depth (TeNeXt's drop path 0.3). `classify` measured on the
2-core development machine, 2 torch threads, 1024x128 scans: obstacle course (35k voxels) ~90 ms
median, rough terrain (19k) ~55 ms, open field (11k) ~37 ms.

Everything is built from a frozen `NetworkConfig`; a checkpoint is the config as a plain dict
plus the state_dict, so a file alone rebuilds the network. Initialisation draws only from the
torch.Generator passed in (default: seeded 0), never from the global RNG.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as functional

from husky_sim.config import constrained, from_mapping
from husky_sim.errors import InputError
from husky_sim.perception.sparse import (
    DownsampleConv3d,
    SparseTensor,
    SubmanifoldConv3d,
    TransposedConv3d,
)
from husky_sim.perception.voxels import (
    FEATURE_CHANNELS,
    FEATURE_CHOICES,
    Voxelization,
    batch_coordinates,
    voxelize,
)

CHECKPOINT_FORMAT = "husky-sim-traversability-1"
SKIP_MODES: tuple[str, ...] = ("add", "concat")


@dataclass(frozen=True)
class NetworkConfig:
    """Architecture of the traversability network (channels per stage, kernel sizes)."""

    voxel_size: float = constrained(0.2, positive=True)  # m
    input_features: str = constrained("occupancy", choices=FEATURE_CHOICES)
    stem_channels: int = constrained(16, positive=True)
    stem_kernel_size: int = constrained(3, positive=True)  # odd
    encoder_channels: tuple[int, ...] = constrained((16, 32, 64, 128), positive=True)
    decoder_channels: tuple[int, ...] = constrained((64, 32, 16, 16), positive=True)
    decoder_skips: tuple[bool, ...] = (True, True, True, True)  # coarsest first
    skip_mode: str = constrained("add", choices=SKIP_MODES)  # "add" needs equal channels
    encoder_blocks: tuple[int, ...] = constrained((1, 1, 1, 1), nonnegative=True)  # per stage
    decoder_blocks: tuple[int, ...] = constrained((1, 1, 1, 1), nonnegative=True)  # coarsest first
    block_kernel_size: int = constrained(3, positive=True)  # odd
    bottleneck_divisor: int = constrained(4, positive=True)
    sampling_kernel_size: int = constrained(2, positive=True)  # stride-2 down/up convolutions
    # Per-point head: each point's decoder feature (its voxel's) with the point's own offset
    # inside the voxel, through a two-layer MLP (ReLU between); points of one voxel may then
    # differ (a curb's top and the ground beside it). False: the first models' per-voxel head.
    point_head: bool = False

    def __post_init__(self) -> None:
        for name in ("stem_kernel_size", "block_kernel_size"):
            if getattr(self, name) % 2 != 1:
                raise InputError(f"{name}: expected an odd kernel size, got {getattr(self, name)}")
        stages = len(self.encoder_channels)
        if stages == 0:
            raise InputError("encoder_channels: expected at least one stage, got none")
        for name in ("decoder_channels", "decoder_skips", "encoder_blocks", "decoder_blocks"):
            if len(getattr(self, name)) != stages:
                raise InputError(
                    f"{name}: expected {stages} entries (one per encoder stage), got "
                    f"{len(getattr(self, name))}"
                )
        if self.skip_mode not in SKIP_MODES:
            raise InputError(f"skip_mode: expected add or concat, got {self.skip_mode!r}")
        if self.skip_mode == "add":
            sources = (self.stem_channels, *self.encoder_channels[:-1])[::-1]
            for index, (skip, channels, source) in enumerate(
                zip(self.decoder_skips, self.decoder_channels, sources, strict=True)
            ):
                if skip and channels != source:
                    raise InputError(
                        f"decoder_channels[{index}]: skip_mode add needs {source} channels "
                        f"(the encoder's at that stride), got {channels}"
                    )
        if self.input_features not in FEATURE_CHOICES:
            raise InputError(
                f"input_features: expected one of {', '.join(FEATURE_CHOICES)}, "
                f"got {self.input_features!r}"
            )

    @property
    def in_channels(self) -> int:
        return FEATURE_CHANNELS[self.input_features]


def _linear(
    in_channels: int, out_channels: int, bias: bool, generator: torch.Generator
) -> torch.nn.Linear:
    """nn.Linear without touching the global RNG: truncated normal std 0.02 (ConvNeXt).

    Built on the meta device and given empty storage directly (what torch.nn.utils.skip_init
    does, without its `to_empty`, whose first call imports sympy through torch.fx: ~0.8 s)."""
    layer = torch.nn.Linear(in_channels, out_channels, bias=bias, device="meta")
    layer.weight = torch.nn.Parameter(torch.empty(out_channels, in_channels))
    if bias:
        layer.bias = torch.nn.Parameter(torch.empty(out_channels))
    torch.nn.init.trunc_normal_(layer.weight, std=0.02, a=-0.04, b=0.04, generator=generator)
    if bias:
        torch.nn.init.zeros_(layer.bias)
    return layer


class ResidualBlock(torch.nn.Module):
    """TeNeXt block: reduce (linear+LN), k^3 conv, expand (linear+LN), GELU, add the shortcut."""

    def __init__(
        self,
        in_channels: int,
        channels: int,
        kernel_size: int,
        bottleneck_divisor: int,
        generator: torch.Generator,
    ) -> None:
        super().__init__()
        inner = max(channels // bottleneck_divisor, 1)
        self.reduce = _linear(in_channels, inner, False, generator)
        self.reduce_norm = torch.nn.LayerNorm(inner)
        self.conv = SubmanifoldConv3d(inner, inner, kernel_size, generator=generator)
        self.expand = _linear(inner, channels, False, generator)
        self.expand_norm = torch.nn.LayerNorm(channels)
        self.shortcut = None
        self.shortcut_norm = None
        if in_channels != channels:
            self.shortcut = _linear(in_channels, channels, False, generator)
            self.shortcut_norm = torch.nn.LayerNorm(channels)

    def forward(self, tensor: SparseTensor) -> SparseTensor:
        hidden = self.reduce_norm(self.reduce(tensor.features))
        hidden = self.conv(tensor.with_features(hidden)).features
        hidden = functional.gelu(self.expand_norm(self.expand(hidden)))
        shortcut = tensor.features
        if self.shortcut is not None:
            shortcut = self.shortcut_norm(self.shortcut(shortcut))
        return tensor.with_features(hidden + shortcut)


class _NormalisedConv(torch.nn.Module):
    """A sparse convolution followed by LayerNorm and ReLU (stem, down and up steps)."""

    def __init__(self, conv: torch.nn.Module, channels: int) -> None:
        super().__init__()
        self.conv = conv
        self.norm = torch.nn.LayerNorm(channels)

    def forward(self, tensor: SparseTensor) -> SparseTensor:
        output = self.conv(tensor)
        return output.with_features(functional.relu(self.norm(output.features)))


def _stage(
    in_channels: int,
    channels: int,
    blocks_count: int,
    config: NetworkConfig,
    generator: torch.Generator,
) -> torch.nn.Sequential:
    blocks = []
    for index in range(blocks_count):
        blocks.append(
            ResidualBlock(
                in_channels if index == 0 else channels,
                channels,
                config.block_kernel_size,
                config.bottleneck_divisor,
                generator,
            )
        )
    if not blocks and in_channels != channels:
        blocks.append(_PointwiseProjection(in_channels, channels, generator))
    return torch.nn.Sequential(*blocks)


class _PointwiseProjection(torch.nn.Module):
    """Linear + LayerNorm channel change, used where a stage has no residual blocks."""

    def __init__(self, in_channels: int, channels: int, generator: torch.Generator) -> None:
        super().__init__()
        self.linear = _linear(in_channels, channels, False, generator)
        self.norm = torch.nn.LayerNorm(channels)

    def forward(self, tensor: SparseTensor) -> SparseTensor:
        return tensor.with_features(self.norm(self.linear(tensor.features)))


class TraversabilityNetwork(torch.nn.Module):
    """Per-voxel traversability logits from a voxelised cloud; see the module docstring."""

    def __init__(
        self, config: NetworkConfig | None = None, generator: torch.Generator | None = None
    ) -> None:
        super().__init__()
        self.config = config if config is not None else NetworkConfig()
        if generator is None:
            generator = torch.Generator().manual_seed(0)
        config = self.config
        sampling = config.sampling_kernel_size
        self.stem = _NormalisedConv(
            SubmanifoldConv3d(
                config.in_channels,
                config.stem_channels,
                config.stem_kernel_size,
                generator=generator,
            ),
            config.stem_channels,
        )
        self.downs = torch.nn.ModuleList()
        self.encoder = torch.nn.ModuleList()
        skip_channels = [config.stem_channels]
        previous = config.stem_channels
        for channels, blocks in zip(config.encoder_channels, config.encoder_blocks, strict=True):
            conv = DownsampleConv3d(previous, channels, sampling, generator=generator)
            self.downs.append(_NormalisedConv(conv, channels))
            self.encoder.append(_stage(channels, channels, blocks, config, generator))
            skip_channels.append(channels)
            previous = channels
        self.ups = torch.nn.ModuleList()
        self.decoder = torch.nn.ModuleList()
        for index, channels in enumerate(config.decoder_channels):
            conv = TransposedConv3d(previous, channels, sampling, generator=generator)
            self.ups.append(_NormalisedConv(conv, channels))
            concatenated = config.decoder_skips[index] and config.skip_mode == "concat"
            skip = skip_channels[-2 - index] if concatenated else 0
            blocks = config.decoder_blocks[index]
            self.decoder.append(_stage(channels + skip, channels, blocks, config, generator))
            previous = channels
        if config.point_head:
            self.point_hidden = _linear(previous + 3, previous, True, generator)
            self.head = _linear(previous, 1, True, generator)
        else:
            self.head = _linear(previous, 1, True, generator)

    def forward(self, tensor: SparseTensor) -> torch.Tensor:
        """Traversable logits (N_voxels,) for the level-0 voxels of `tensor`, in its row order
        (the per-voxel head; with `point_head`, use `points_forward`)."""
        if self.config.point_head:
            raise RuntimeError("forward: a point-head network scores points (points_forward)")
        return self.head(self.features(tensor)).squeeze(1)

    def points_forward(
        self, tensor: SparseTensor, point_rows: torch.Tensor, point_offsets: torch.Tensor | None
    ) -> torch.Tensor:
        """Traversable logits (N_points,): each point's voxel row in `point_rows`; with
        `point_head`, its offset inside the voxel (N_points, 3) in voxel edges, -0.5 .. 0.5."""
        features = self.features(tensor)
        if not self.config.point_head:
            return self.head(features).squeeze(1)[point_rows]
        if point_offsets is None:
            raise ValueError("points_forward: a point-head network needs the point offsets")
        # point_hidden([feature, offset]) = W_f feature + W_o offset + b, with W_f feature
        # taken once per voxel (3x fewer rows than points), then ReLU (GELU's erf on every
        # point's channels cost 20 ms per 100k-point scan, measured; ReLU 1 ms).
        channels = features.shape[1]
        weight = self.point_hidden.weight
        per_voxel = torch.addmm(self.point_hidden.bias, features, weight[:, :channels].T)
        hidden = per_voxel[point_rows].addmm_(point_offsets, weight[:, channels:].T)
        return self.head(torch.relu_(hidden)).squeeze(1)

    def features(self, tensor: SparseTensor) -> torch.Tensor:
        """The decoder's last features (N_voxels, C) for the level-0 voxels of `tensor`."""
        output = self.stem(tensor)
        skips = [output]
        for down, stage in zip(self.downs, self.encoder, strict=True):
            output = stage(down(output))
            skips.append(output)
        for index, (up, stage) in enumerate(zip(self.ups, self.decoder, strict=True)):
            output = up(output)
            if self.config.decoder_skips[index]:
                skip = skips[-2 - index].features
                if self.config.skip_mode == "add":
                    output = output.with_features(output.features + skip)
                else:
                    output = output.with_features(torch.cat([output.features, skip], 1))
            output = stage(output)
        return output.features

    def voxelize(self, points: np.ndarray) -> Voxelization:
        """Voxelise a cloud (structured or (N, 3) xyz, metres, sensor frame) as configured."""
        config = self.config
        return voxelize(points, config.voxel_size, config.input_features, config.point_head)

    def prepare(self, clouds: Sequence[Voxelization]) -> tuple[SparseTensor, torch.Tensor]:
        """One batched tensor for several voxelised clouds, and the point->row map of all points.

        Point rows are the clouds' points concatenated in order, so per-point logits of the batch
        are `forward(tensor)[point_rows]`.
        """
        coordinates, features = batch_coordinates(list(clouds))
        point_rows, start = [], 0
        for cloud in clouds:
            point_rows.append(cloud.point_to_voxel + start)
            start += cloud.voxel_count
        tensor = SparseTensor.from_coordinates(
            torch.from_numpy(coordinates), torch.from_numpy(features)
        )
        return tensor, torch.from_numpy(np.concatenate(point_rows))

    def point_logits(self, clouds: Sequence[Voxelization]) -> torch.Tensor:
        """Per-point logits (sum N,) of voxelised clouds, differentiable (for training)."""
        tensor, point_rows = self.prepare(clouds)
        return self.points_forward(tensor, point_rows, _offsets(clouds))

    def classify(self, points: np.ndarray) -> np.ndarray:
        """Traversable probability (N,) float32 of every point of one cloud (sensor frame).

        The cloud must be finite (non-finite points are an InputError: drop and count them
        first); an empty cloud gives an empty result. Runs without autograd.
        """
        cloud = self.voxelize(points)
        if cloud.point_count == 0:
            return np.zeros(0, dtype=np.float32)
        with torch.inference_mode():
            tensor, point_rows = self.prepare([cloud])
            if self.config.point_head:
                logits = self.points_forward(tensor, point_rows, _offsets([cloud]))
                return torch.sigmoid(logits).numpy().astype(np.float32, copy=False)
            probabilities = torch.sigmoid(self.forward(tensor)).numpy()
        return probabilities[cloud.point_to_voxel].astype(np.float32, copy=False)

    def parameter_count(self) -> int:
        return sum(parameter.numel() for parameter in self.parameters())

    def checkpoint(self, metadata: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Config (plain dict), state_dict and free-form metadata (threshold, data seeds...)."""
        return {
            "format": CHECKPOINT_FORMAT,
            "config": _plain(dataclasses.asdict(self.config)),
            "state_dict": self.state_dict(),
            "metadata": dict(metadata or {}),
        }

    @classmethod
    def from_checkpoint(
        cls, checkpoint: Mapping[str, Any], source: str = ""
    ) -> TraversabilityNetwork:
        """Rebuild a network from `checkpoint()` output; a malformed one is an InputError."""
        prefix = f"{source}: " if source else ""
        if not isinstance(checkpoint, Mapping) or checkpoint.get("format") != CHECKPOINT_FORMAT:
            raise InputError(f"{prefix}not a {CHECKPOINT_FORMAT} checkpoint")
        config = from_mapping(NetworkConfig, checkpoint.get("config"), "config", source)
        network = cls(config)
        try:
            network.load_state_dict(checkpoint["state_dict"])
        except (KeyError, RuntimeError, TypeError) as error:
            first = str(error).strip().splitlines()[0] if str(error).strip() else type(error)
            raise InputError(f"{prefix}state_dict does not match the config: {first}") from None
        return network.eval()


def _offsets(clouds: Sequence[Voxelization]) -> torch.Tensor | None:
    """The clouds' per-point offsets inside their voxels, concatenated (None without them)."""
    if any(cloud.point_offsets is None for cloud in clouds):
        return None
    return torch.from_numpy(np.concatenate([cloud.point_offsets for cloud in clouds]))


def _plain(value: Any) -> Any:
    """Tuples to lists, recursively, so the config is YAML/JSON-like and `from_mapping` reads it."""
    if isinstance(value, (tuple, list)):
        return [_plain(item) for item in value]
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    return value


def save_network(
    network: TraversabilityNetwork, path: str | Path, metadata: Mapping[str, Any] | None = None
) -> None:
    """Write the checkpoint (config + state_dict + metadata) with torch.save."""
    torch.save(network.checkpoint(metadata), Path(path))


def load_network(path: str | Path) -> tuple[TraversabilityNetwork, dict[str, Any]]:
    """Load a checkpoint file (weights_only, no pickled code): the network in eval mode and its
    metadata. A missing, unreadable or mismatched file is an InputError naming the path."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: model file not found")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises many types for a corrupt file
        raise InputError(f"{path}: unreadable model file ({type(error).__name__})") from None
    network = TraversabilityNetwork.from_checkpoint(checkpoint, source=str(path))
    return network, dict(checkpoint.get("metadata", {}))
