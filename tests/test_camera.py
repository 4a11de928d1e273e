"""Offscreen camera: renders the scene it looks at, names missing cameras, frees its context."""

from __future__ import annotations

import os
import subprocess
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported, as the CLI does

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from husky_sim.errors import InputError  # noqa: E402
from husky_sim.sensors.camera import (  # noqa: E402
    GL_PACKAGES,
    Camera,
    CameraConfig,
    GlUnavailableError,
    select_gl_backend,
)

SCENE_XML = """
<mujoco>
  <worldbody>
    <light pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="10 10 1" rgba="0.2 0.2 0.2 1"/>
    <geom name="target" type="box" size="0.5 2 1" pos="3 0 1" rgba="1 0 0 1"/>
    <body name="robot" pos="0 0 0.3">
      <geom name="chassis" type="box" size="0.4 0.3 0.2"/>
      <camera name="front_camera" pos="0.45 0 0.3" xyaxes="0 -1 0 0 0 1" fovy="60"/>
    </body>
  </worldbody>
</mujoco>"""


def make_camera(config: CameraConfig) -> tuple[Camera, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(SCENE_XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    try:
        return Camera(config, model), data
    except GlUnavailableError as error:  # only where EGL truly cannot start
        pytest.skip(str(error))


def test_front_camera_sees_the_red_box():
    camera, data = make_camera(CameraConfig(enabled=True, width=160, height=120))
    with camera:
        data.time = 1.5
        image = camera.sample(data)
    assert image.data.shape == (120, 160, 3) and image.data.dtype == np.uint8
    assert (image.width, image.height, image.encoding) == (160, 120, "rgb8")
    assert image.stamp == 1.5 and image.camera == "front_camera"
    centre = image.data[50:70, 70:90].astype(int)
    assert np.all(centre[..., 0] > 100) and np.all(centre[..., 0] > 2 * centre[..., 1:].max(-1))
    camera.close()  # a second close is harmless


def test_images_larger_than_the_model_framebuffer():
    camera, data = make_camera(CameraConfig(width=800, height=700))
    with camera:
        assert camera.sample(data).data.shape == (700, 800, 3)


def test_unknown_camera_lists_the_cameras():
    model = mujoco.MjModel.from_xml_string(SCENE_XML)
    with pytest.raises(InputError, match="no camera named 'chase'.*front_camera"):
        Camera(CameraConfig(camera="chase"), model)


def test_gl_backend_choice_is_left_to_an_explicit_setting():
    assert select_gl_backend({"MUJOCO_GL": "osmesa"}) == "osmesa"
    environment: dict[str, str] = {}
    select_gl_backend(environment)  # mujoco is already imported here: nothing changes
    assert "MUJOCO_GL" not in environment
    assert "libegl1" in GL_PACKAGES and "libgl1-mesa-dri" in GL_PACKAGES


def test_without_a_usable_gl_the_error_names_the_packages():
    script = (
        "import mujoco\n"
        "from husky_sim.sensors.camera import Camera, CameraConfig, GlUnavailableError\n"
        f"model = mujoco.MjModel.from_xml_string('''{SCENE_XML}''')\n"
        "try:\n"
        "    Camera(CameraConfig(), model).close()\n"
        "    print('rendered')\n"
        "except GlUnavailableError as error:\n"
        "    print(error)\n"
    )
    environment = {key: value for key, value in os.environ.items() if key != "DISPLAY"}
    environment["MUJOCO_GL"] = "glfw"  # needs a display, which this process does not have
    result = subprocess.run(
        [sys.executable, "-c", script], env=environment, capture_output=True, text=True, timeout=60
    )
    if result.stdout.strip() == "rendered":
        pytest.skip("GLFW found a display here")
    message = result.stdout.strip().splitlines()[-1]
    assert GL_PACKAGES in message and "MUJOCO_GL=glfw" in message


def test_the_husky_wheels_are_visible():
    """A camera 1 m beside the front left wheel, level with its axle: the tyre fills a disc
    at the image centre (dark rubber) that, with the visual group hidden, shows the scene
    behind it — the wheels' collision geoms (group 3) are never drawn."""
    from husky_sim.sim.husky import SCENE_XML as HUSKY_SCENE_XML

    spec = mujoco.MjSpec.from_file(str(HUSKY_SCENE_XML))
    wheel_centre = np.array([0.256, 0.275, 0.1651])  # base frame = world at qpos0
    distance, fovy = 1.0, 40.0
    spec.worldbody.add_camera(
        name="wheel_camera",
        pos=wheel_centre + [0.0, distance, 0.0],
        xyaxes=[-1.0, 0.0, 0.0, 0.0, 0.0, 1.0],  # looking along -y at the wheel's outer face
        fovy=fovy,
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    width = height = 120
    try:
        camera = Camera(CameraConfig(camera="wheel_camera", width=width, height=height), model)
    except GlUnavailableError as error:
        pytest.skip(str(error))
    with camera:
        shown = camera.sample(data).data.astype(int)
        hidden_visuals = mujoco.MjvOption()
        hidden_visuals.geomgroup[2] = 0
        camera.renderer.update_scene(data, camera=camera.camera_id, scene_option=hidden_visuals)
        hidden = camera.renderer.render().astype(int)
    # Pixel radius of the tyre's outer face (0.057 m nearer than the axle's centre).
    face_distance = distance - 0.05715
    radius_px = 0.1651 / (face_distance * np.tan(np.radians(fovy / 2))) * height / 2
    rows, columns = np.mgrid[0:height, 0:width]
    offset = np.hypot(rows + 0.5 - height / 2, columns + 0.5 - width / 2)
    tyre = offset < 0.85 * radius_px
    assert tyre.sum() > 1500  # ~48 px across
    rubber = (shown.max(axis=-1) < 50) & (np.ptp(shown, axis=-1) < 8)  # dark and grey
    assert rubber[tyre].mean() > 0.98
    assert rubber[offset > 1.6 * radius_px].mean() < 0.35  # sky, floor and yellow chassis
    assert (hidden[tyre].max(axis=-1) >= 50).mean() > 0.9  # without the tyre: the background
