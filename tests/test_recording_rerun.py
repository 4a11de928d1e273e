"""run.rrd: the robot drawn from its MJCF visual geoms, and the layout the file opens in."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import rerun as rr

from husky_sim.recording.rerun import RerunRecorder
from husky_sim.recording.robot_geometry import geom_color, robot_shapes, shape_archetype
from husky_sim.sensors.camera import Image
from husky_sim.sim.semantics import CLASS_IDS, GeomSemantics
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import WorldConfig

WHEELS = ("front_left_wheel", "front_right_wheel", "rear_left_wheel", "rear_right_wheel")
BASE_VISUALS = {
    "chassis_visual",
    "front_bumper_visual",
    "rear_bumper_visual",
    "top_plate_visual",
    "lidar_mast",
    "lidar_housing_visual",
    "gnss_pole",
    "gnss_antenna_visual",
}

# A robot posed away from the origin (turned 90 deg about z) with one geom of every kind.
SHAPES_XML = """
<mujoco>
  <asset>
    <mesh name="tetra" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/>
    <material name="red" rgba="1 0 0 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="robot" pos="3 2 1" quat="0.7071068 0 0 0.7071068">
      <freejoint/>
      <geom name="box" type="box" size="0.1 0.2 0.3" pos="1 0 0" material="red"/>
      <geom name="capsule" type="capsule" size="0.05 0.25" pos="0 0 0.5" rgba="0 1 0 0.5"/>
      <geom name="ball" type="sphere" size="0.07" pos="0 1 0"/>
      <geom name="egg" type="ellipsoid" size="0.1 0.2 0.3"/>
      <geom name="tetra" type="mesh" mesh="tetra" pos="0 0 -1"/>
      <geom name="hidden" type="box" size="1 1 1" group="3"/>
      <body name="arm" pos="0 0 1" euler="90 0 0">
        <geom name="link" type="cylinder" size="0.02 0.4"/>
      </body>
    </body>
  </worldbody>
</mujoco>"""


def robot_semantics(model: mujoco.MjModel) -> GeomSemantics:
    robot = model.geom_bodyid > 0
    class_id = np.where(robot, CLASS_IDS["robot"], CLASS_IDS["ground"]).astype(np.int16)
    return GeomSemantics(class_id, ~robot)


@pytest.fixture(scope="module")
def husky():
    model, semantics = build_world(WorldConfig(size=(20.0, 20.0))).compile()
    return model, semantics


def test_husky_shapes_are_its_visual_geoms_in_the_base_frame(husky):
    model, semantics = husky
    shapes = {shape.name: shape for shape in robot_shapes(model, semantics)}
    tyres = {f"{wheel}_visual" for wheel in WHEELS}
    assert set(shapes) == BASE_VISUALS | tyres  # no collision geom, no world geom
    tyre = shapes["front_left_wheel_visual"]
    assert (tyre.kind, tyre.entity_path) == ("cylinder", "front_left_wheel/front_left_wheel_visual")
    np.testing.assert_allclose(tyre.size[:2], [0.1651, 0.05715])
    np.testing.assert_allclose(tyre.translation, [0.256, 0.275, 0.1651], atol=1e-12)
    np.testing.assert_allclose(tyre.rotation[:, 2], [0.0, 1.0, 0.0], atol=1e-12)  # axle
    assert tyre.color == (15, 15, 15, 255)  # tyre_rubber 0.06
    np.testing.assert_allclose(shapes["rear_right_wheel_visual"].translation[:2], [-0.256, -0.275])
    chassis = shapes["chassis_visual"]
    assert (chassis.kind, chassis.entity_path) == ("box", "base/chassis_visual")
    np.testing.assert_allclose(chassis.size, [0.33, 0.19, 0.10])
    np.testing.assert_allclose(chassis.translation, [0.0, 0.0, 0.23], atol=1e-12)
    assert chassis.color == (250, 199, 13, 255)  # husky_yellow 0.98 0.78 0.05
    archetype = shape_archetype(tyre)
    assert isinstance(archetype, rr.Cylinders3D)


def test_poses_are_relative_to_the_root_body_for_every_kind():
    model = mujoco.MjModel.from_xml_string(SHAPES_XML)
    shapes = {shape.name: shape for shape in robot_shapes(model, robot_semantics(model))}
    assert set(shapes) == {"box", "capsule", "ball", "egg", "tetra", "link"}
    np.testing.assert_allclose(shapes["box"].translation, [1.0, 0.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(shapes["box"].quaternion_xyzw, [0, 0, 0, 1], atol=1e-7)
    assert shapes["box"].color == (255, 0, 0, 255)  # from its material
    assert shapes["capsule"].color == (0, 255, 0, 128)  # its own rgba wins
    assert shapes["ball"].color == (128, 128, 128, 255)  # MuJoCo's default grey
    # a child body's geom: its body's pose composed in (rotated 90 deg about x, 1 m up)
    link = shapes["link"]
    assert link.entity_path == "arm/link"
    np.testing.assert_allclose(link.translation, [0.0, 0.0, 1.0], atol=1e-7)
    np.testing.assert_allclose(link.rotation[:, 2], [0.0, -1.0, 0.0], atol=1e-7)
    # rerun's capsule starts at an end cap; MuJoCo's is centred on its pos
    capsule = shape_archetype(shapes["capsule"])
    assert isinstance(capsule, rr.Capsules3D)
    start = capsule.translations.pa_array.to_pylist()[0]
    np.testing.assert_allclose(start, [0.0, 0.0, 0.25], atol=1e-6)
    assert capsule.lengths.pa_array.to_pylist()[0] == pytest.approx(0.5)
    ball = shape_archetype(shapes["ball"])
    assert isinstance(ball, rr.Ellipsoids3D)
    np.testing.assert_allclose(ball.half_sizes.pa_array.to_pylist()[0], [0.07] * 3, rtol=1e-6)
    tetra = shape_archetype(shapes["tetra"])
    assert isinstance(tetra, rr.Mesh3D)
    vertices = np.array(tetra.vertex_positions.pa_array.to_pylist())
    assert vertices.shape == (4, 3)
    assert vertices[:, 2].min() == pytest.approx(-1.0, abs=1e-6)  # the mesh sits 1 m down


def test_geom_color_follows_mujoco_material_rule():
    model = mujoco.MjModel.from_xml_string(SHAPES_XML)
    assert geom_color(model, model.geom("box").id) == (255, 0, 0, 255)
    assert geom_color(model, model.geom("floor").id) == (128, 128, 128, 255)


def read_back(path):
    """Entity path -> {component column: first row} of the recording, and per blueprint sent
    its views as (kind, origin) pairs and its view content queries. Needs rerun's chunk reader
    (rerun.chunk.RrdReader, not in every rerun version the project supports)."""
    chunk = pytest.importorskip("rerun.chunk", reason="this rerun cannot read .rrd files back")
    reader = chunk.RrdReader(path)

    def columns(one_chunk) -> dict:
        batch = one_chunk.to_record_batch()
        names = [name for name in batch.schema.names if ":" in name]
        return {name: batch.column(name).to_pylist()[0] for name in names}

    entities: dict[str, dict] = {}
    for one_chunk in reader.stream().to_chunks():
        entities.setdefault(one_chunk.entity_path, {}).update(columns(one_chunk))
    blueprints = []
    for store in reader.blueprints():
        views, queries = set(), []
        for one_chunk in reader.stream(store=store).to_chunks():
            fields = columns(one_chunk)
            if "ViewBlueprint:class_identifier" in fields:
                kind = fields["ViewBlueprint:class_identifier"][0]
                views.add((kind, fields["ViewBlueprint:space_origin"][0]))
            queries.extend(fields.get("ViewContents:query", []))
        blueprints.append((views, queries))
    return entities, blueprints


def test_a_recording_holds_the_robot_geometry_and_the_layout(husky, tmp_path):
    model, semantics = husky
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    path = tmp_path / "run.rrd"
    recorder = RerunRecorder(path, "test-run")
    recorder.log_world(model, data, semantics)
    for tick in range(3):
        recorder.set_time(0.1 * tick, tick)
        recorder.log_pose(0.1 * tick, 0.0, 0.0, np.array([1.0, 0.0, 0.0, 0.0]))
        recorder.log_command(0.5, 0.1)
        recorder.log_scalar("plots/xte", 0.01 * tick)
    recorder.log_text("navigator: FOLLOW")
    recorder.close()
    assert path.stat().st_size > 1000
    entities, blueprints = read_back(path)
    assert len(blueprints) == 1
    views, queries = blueprints[0]
    tyre = entities["/world/husky/front_left_wheel/front_left_wheel_visual"]
    assert tyre["Cylinders3D:radii"][0] == pytest.approx(0.1651, rel=1e-6)
    assert tyre["Cylinders3D:lengths"][0] == pytest.approx(0.1143, rel=1e-6)
    np.testing.assert_allclose(tyre["Cylinders3D:centers"][0], [0.256, 0.275, 0.1651], rtol=1e-6)
    chassis = entities["/world/husky/base/chassis_visual"]
    np.testing.assert_allclose(chassis["Boxes3D:half_sizes"][0], [0.33, 0.19, 0.10], rtol=1e-6)
    robot = [path for path in entities if path.startswith("/world/husky/")]
    assert len(robot) == 12 and "/world/husky/body" not in entities
    assert "Transform3D:translation" in entities["/world/husky"]
    assert {"/events", "/plots/xte", "/plots/v_cmd", "/plots/w_cmd"} <= set(entities)
    assert {
        ("3D", "world"),
        ("Map", "map"),
        ("TimeSeries", "plots/xte"),
        ("TimeSeries", "plots/v_cmd"),
        ("TimeSeries", "plots/w_cmd"),
        ("TimeSeries", "plots/imu/angular_velocity"),
        ("TimeSeries", "plots/imu/linear_acceleration"),
        ("TimeSeries", "plots/imu/yaw"),
        ("TextLog", "events"),
    } <= views
    assert "world/**" in queries


def test_a_camera_adds_its_view_at_its_first_frame(tmp_path):
    path = tmp_path / "run.rrd"
    recorder = RerunRecorder(path, "test-camera")
    frame = np.zeros((8, 12, 3), dtype=np.uint8)
    for tick in range(3):
        recorder.set_time(0.2 * tick, tick)
        recorder.log_measurement("camera", Image(0.2 * tick, frame, "front_camera"))
    recorder.close()
    entities, blueprints = read_back(path)
    assert "Image:buffer" in entities["/world/husky/front_camera"]
    assert len(blueprints) == 2  # the layout at creation, and once the camera appeared
    (views, queries) = [
        entry for entry in blueprints if ("2D", "world/husky/front_camera") in entry[0]
    ][0]
    assert ("3D", "world") in views
    assert "- world/husky/front_camera" in queries  # its image is not drawn into the 3D view


def test_a_disabled_recorder_writes_nothing(husky, tmp_path):
    model, semantics = husky
    recorder = RerunRecorder(None, "")
    recorder.log_world(model, mujoco.MjData(model), semantics)
    recorder.close()
    assert list(tmp_path.iterdir()) == []
