"""Ray engines: nearest hits on a static triangle scene plus exact planes, behind one interface.

Two engines answer the same query (`cast`: rays float32 (N, 6), origin and direction, world
frame; distance in units of the direction's length, geometry id in the order the meshes were
given, planes after them, unit normal):

- `embree` (EmbreeEngine): the direct binding of husky_sim.sensors.embree, called from numba
  kernels that release the GIL. The LiDAR fuses its whole sweep into those kernels
  (`fused`), one part per core.
- `open3d` (Open3dEngine): Open3D's `RaycastingScene` over the same triangles, the fallback
  where the direct binding cannot load (another OS or architecture, a missing or different
  libembree4). Open3D is imported only when this engine is built. It holds the GIL for a cast
  but spreads each cast over the cores itself. Planes and primitives are met exactly by the
  same kernels (ray_kernels.nearest_exact), Open3D's triangles after (ray_kernels.keep_nearer).

Both run Embree in robust mode over the same float32 triangles: distances agree within float32
rounding (~1e-6 m), geometry ids everywhere but at grazing hits (a ray through a shared edge or
a silhouette may meet either side).

The engine is chosen when a scene is built (`build_engine`), never cached at import:
`$HUSKY_SIM_RAY_ENGINE` = `embree` (the binding, no fallback: an error if it cannot load),
`open3d`, or unset / `auto` (embree, falling back to open3d with one
RayEngineFallbackWarning naming the reason). `$HUSKY_SIM_EMBREE` points the binding at
another libembree4.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from husky_sim.errors import InputError
from husky_sim.sensors import ray_kernels
from husky_sim.sensors.embree import MISS, EmbreeScene, EmbreeUnavailableError

ENGINE_VARIABLE = "HUSKY_SIM_RAY_ENGINE"
ENGINES = ("embree", "open3d")

# Meshes of a scene: (vertices (V, 3) m, triangles (T, 3) vertex indices), geometry ids in order.
Meshes = Sequence[tuple[np.ndarray, np.ndarray]]


class RayEngineFallbackWarning(UserWarning):
    """The Embree binding could not load; Open3D's ray caster is used instead."""


class RayEngine(Protocol):
    """A committed scene of triangle meshes that answers nearest-hit queries."""

    name: str  # "embree" or "open3d"
    releases_gil: bool  # casts on several threads at once run in parallel
    fused: bool  # offers `triangles` (ray_kernels.TriangleScene) to the compiled sweep kernels

    def cast_triangles(
        self, rays: np.ndarray, distance: np.ndarray, geometry: np.ndarray, normal: np.ndarray
    ) -> None:
        """Rays float32 (N, 6) meet the meshes within their current hits (distance float32
        (N,), inf: none; geometry id uint32 (N,); unit normal float32 (N, 3)), in place: a
        triangle at or before the current hit takes its place."""
        ...

    def cast(
        self,
        rays: np.ndarray,
        exact: ray_kernels.ExactShapes,
        distance: np.ndarray,
        geometry: np.ndarray,
        normal: np.ndarray,
    ) -> None:
        """Nearest hits of rays float32 (N, 6) on the exact shapes and the meshes (ids as
        `exact` and the mesh order give them), in place: distance float32 (N,) (inf: none),
        geometry id uint32 (N,) (MISS: none), unit normal float32 (N, 3) (zero: none)."""
        ...


class EmbreeEngine:
    """The direct Embree binding (husky_sim.sensors.embree). Raises EmbreeUnavailableError
    when the library does not load or fails its checks."""

    name = "embree"
    releases_gil = True
    fused = True

    def __init__(self, meshes: Meshes) -> None:
        self.scene = EmbreeScene()
        for vertices, triangles in meshes:
            self.scene.add_triangles(vertices, triangles)
        self.scene.commit()
        # rtcIntersect8's address and the RTCScene, for kernels.
        self.triangles = ray_kernels.TriangleScene(
            self.scene.intersect8, self.scene.handle, self.scene.geometry_count
        )

    def cast_triangles(
        self, rays: np.ndarray, distance: np.ndarray, geometry: np.ndarray, normal: np.ndarray
    ) -> None:
        """See RayEngine.cast_triangles (ray_kernels.triangles_within; rays contiguous)."""
        ray_kernels.triangles_within(self.triangles, rays, 0, len(rays), distance, geometry, normal)

    def cast(
        self,
        rays: np.ndarray,
        exact: ray_kernels.ExactShapes,
        distance: np.ndarray,
        geometry: np.ndarray,
        normal: np.ndarray,
    ) -> None:
        """See RayEngine.cast (ray_kernels.cast_exact_first; rays contiguous)."""
        ray_kernels.cast_exact_first(
            self.triangles, exact, rays, 0, len(rays), distance, geometry, normal
        )


class Open3dEngine:
    """Open3D's RaycastingScene over the same triangles (imported here, only when used)."""

    name = "open3d"
    releases_gil = False
    fused = False

    def __init__(self, meshes: Meshes) -> None:
        import open3d as o3d

        self._tensor = o3d.core.Tensor
        self.scene = o3d.t.geometry.RaycastingScene()
        self.meshes = len(meshes)
        for expected, (vertices, triangles) in enumerate(meshes):
            geometry_id = self.scene.add_triangles(
                self._tensor(np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)),
                self._tensor(np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1, 3)),
            )
            if geometry_id != expected:
                raise RuntimeError("Open3D geometry ids are not consecutive")

    def cast_triangles(
        self, rays: np.ndarray, distance: np.ndarray, geometry: np.ndarray, normal: np.ndarray
    ) -> None:
        """See RayEngine.cast_triangles (Open3D's cast_rays, then ray_kernels.keep_nearer)."""
        if self.meshes == 0 or len(rays) == 0:
            return
        hits = self.scene.cast_rays(self._tensor(np.ascontiguousarray(rays, dtype=np.float32)))
        ray_kernels.keep_nearer(
            distance,
            geometry,
            normal,
            hits["t_hit"].numpy(),
            hits["geometry_ids"].numpy(),
            hits["primitive_normals"].numpy(),
        )

    def cast(
        self,
        rays: np.ndarray,
        exact: ray_kernels.ExactShapes,
        distance: np.ndarray,
        geometry: np.ndarray,
        normal: np.ndarray,
    ) -> None:
        """See RayEngine.cast (ray_kernels.nearest_exact, then cast_triangles)."""
        rays = np.ascontiguousarray(rays, dtype=np.float32)
        ray_kernels.nearest_exact(exact, rays, 0, len(rays), distance, geometry, normal)
        self.cast_triangles(rays, distance, geometry, normal)


def requested_engine() -> str:
    """$HUSKY_SIM_RAY_ENGINE, read now: "embree", "open3d" or "auto" (unset or empty)."""
    value = os.environ.get(ENGINE_VARIABLE, "").strip().lower() or "auto"
    if value not in (*ENGINES, "auto"):
        raise InputError(f"{ENGINE_VARIABLE}: expected embree, open3d or auto, got {value!r}")
    return value


def build_engine(meshes: Meshes, name: str | None = None) -> RayEngine:
    """A committed scene of `meshes` on engine `name` ("embree", "open3d", "auto"; None: the
    environment's, requested_engine). "auto" tries Embree and falls back to Open3D with one
    RayEngineFallbackWarning; "embree" raises EmbreeUnavailableError instead."""
    choice = requested_engine() if name is None else name
    if choice not in (*ENGINES, "auto"):
        raise ValueError(f"ray engine: expected embree, open3d or auto, got {choice!r}")
    if choice == "open3d":
        return Open3dEngine(meshes)
    try:
        return EmbreeEngine(meshes)
    except EmbreeUnavailableError as error:
        if choice == "embree":
            raise
        reason = str(error)
    try:
        engine = Open3dEngine(meshes)
    except ImportError as error:
        raise EmbreeUnavailableError(
            f"Embree binding unavailable ({reason}) and Open3D cannot load ({error})"
        ) from None
    # One line (no source line under it), once per reason and process, as warnings.warn
    # would keep it (the module's __warningregistry__).
    warnings.warn_explicit(
        f"husky-sim: Embree binding unavailable ({reason}); using Open3D's ray caster",
        RayEngineFallbackWarning,
        filename=__file__,
        lineno=0,
        module=__name__,
        registry=globals().setdefault("__warningregistry__", {}),
    )
    return engine


def same_engine(engine: RayEngine, meshes: Meshes) -> RayEngine:
    """A new scene of `meshes` on the engine `engine` runs on (no new choice, no warning)."""
    return build_engine(meshes, engine.name)


def count_crossings(
    engine: RayEngine, rays: np.ndarray, step_m: float = 1e-5, max_crossings: int = 1024
) -> np.ndarray:
    """How many surfaces of the scene each ray float32 (N, 6) (unit directions) crosses, int64
    (N,): cast, restart `step_m` past the hit, until every ray misses. A ray through a shared
    edge or vertex counts one crossing there; odd counts put the origin inside a closed mesh."""
    rays = np.array(rays, dtype=np.float32).reshape(-1, 6)
    count = np.zeros(len(rays), dtype=np.int64)
    no_shapes = ray_kernels.no_exact_shapes()
    active = np.arange(len(rays))
    for _ in range(max_crossings):
        if active.size == 0:
            return count
        current = np.ascontiguousarray(rays[active])
        distance = np.empty(len(active), dtype=np.float32)
        geometry = np.empty(len(active), dtype=np.uint32)
        normal = np.empty((len(active), 3), dtype=np.float32)
        engine.cast(current, no_shapes, distance, geometry, normal)
        hit = geometry != MISS
        active = active[hit]
        count[active] += 1
        advance = (distance[hit] + np.float32(step_m))[:, None]
        rays[active, :3] = current[hit, :3] + advance * current[hit, 3:]
    raise RuntimeError(f"count_crossings: a ray crossed more than {max_crossings} surfaces")
