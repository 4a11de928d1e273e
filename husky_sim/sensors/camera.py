"""Offscreen RGB camera through `mujoco.Renderer` -> `Image`. Off by default in scenarios.

Headless rendering needs `MUJOCO_GL` set *before mujoco is first imported* (MuJoCo picks its
OpenGL backend at import): `egl` (Mesa's llvmpipe on CPU machines, the NVIDIA driver on GPU
ones) or `osmesa`. `select_gl_backend()` makes that choice and does not import mujoco itself,
so an entry point can call it first. Without a working backend, `Camera` raises
`GlUnavailableError` naming the packages to install.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from collections.abc import MutableMapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError

if TYPE_CHECKING:
    import mujoco

GL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri libglvnd0"


class GlUnavailableError(InputError):
    """No OpenGL context for offscreen rendering (one line naming what to install)."""


def select_gl_backend(environ: MutableMapping[str, str] | None = None) -> str:
    """Set MUJOCO_GL to `egl` (or `osmesa` when only OSMesa is installed) unless already set.

    Returns the backend in force. Call before anything imports mujoco; once mujoco is imported
    the variable no longer matters and is left alone.
    """
    environ = os.environ if environ is None else environ
    if environ.get("MUJOCO_GL") or "mujoco" in sys.modules:
        return environ.get("MUJOCO_GL", "")
    backend = "egl"
    if ctypes.util.find_library("EGL") is None and ctypes.util.find_library("OSMesa"):
        backend = "osmesa"
    environ["MUJOCO_GL"] = backend
    return backend


@dataclass(frozen=True)
class CameraConfig:
    """YAML section `camera` (one per camera: front, chase, ...)."""

    enabled: bool = constrained(False)
    rate_hz: float = constrained(5.0, positive=True, max=60.0)
    latency_s: float = constrained(0.0, nonnegative=True)
    camera: str = constrained("front_camera")  # name of an MJCF <camera> (or chase_camera)
    width: int = constrained(640, min=16, max=4096)
    height: int = constrained(480, min=16, max=4096)
    shadows: bool = constrained(False)  # shadows cost ~2x on a software renderer


@dataclass(frozen=True)
class Image:
    """One frame (like sensor_msgs/Image): data uint8 (height, width, 3), RGB, row 0 on top."""

    stamp: float
    data: np.ndarray
    camera: str
    encoding: str = "rgb8"

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])


class Camera:
    """Renders the named MJCF camera offscreen; call `close()` (or use `with`) when done."""

    def __init__(self, config: CameraConfig, model: mujoco.MjModel) -> None:
        import mujoco

        self.config = config
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, config.camera)
        if self.camera_id < 0:
            names = [model.camera(index).name for index in range(model.ncam)]
            raise InputError(
                f"camera.camera: no camera named {config.camera!r} in the model "
                f"(cameras: {', '.join(names) or 'none'})"
            )
        # The offscreen framebuffer is sized from the model; grow it to fit the image.
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, config.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, config.height)
        try:
            self.renderer = mujoco.Renderer(model, height=config.height, width=config.width)
        except Exception as error:  # EGL/OSMesa/GLFW each fail with their own exception type
            backend = os.environ.get("MUJOCO_GL", "") or "unset (glfw, needs a display)"
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise GlUnavailableError(
                f"camera: cannot create an OpenGL context (MUJOCO_GL={backend}: {reason}); "
                f"install {GL_PACKAGES} (or libosmesa6 with MUJOCO_GL=osmesa) and set "
                "MUJOCO_GL before mujoco is imported"
            ) from None
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = config.shadows
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False

    def sample(self, data: mujoco.MjData) -> Image:
        """Render the camera at data.time (kinematics of `data` must be current)."""
        self.renderer.update_scene(data, camera=self.camera_id)
        pixels = self.renderer.render()
        return Image(stamp=float(data.time), data=pixels, camera=self.config.camera)

    def close(self) -> None:
        """Free the GL context and buffers (safe to call twice)."""
        renderer = getattr(self, "renderer", None)
        if renderer is not None:
            renderer.close()
            self.renderer = None

    def __enter__(self) -> Camera:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
