"""GNSS-RTK: noise per fix mode, time correlation, sky blockage, base range, outages, lat/lon."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from husky_sim.config import from_mapping
from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame
from husky_sim.sensors.gnss import FixStatus, Gnss, GnssConfig, NavSatFix, SkyScene
from husky_sim.sensors.raycast import Raycaster
from husky_sim.sim.semantics import CLASS_IDS, GeomSemantics

# A 12 m tall, 40 m long wall whose face is 1 m from the antenna when the robot is at WALL_SPOT.
YARD_XML = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <geom name="wall" type="box" size="0.5 20 6" pos="51.5 0 6"/>
    <body name="robot" mocap="true" pos="0 0 0.3">
      <geom name="chassis" type="box" size="0.5 0.35 0.2" contype="0" conaffinity="0"/>
      <geom name="mast" type="cylinder" size="0.02 0.4" pos="0.3 0 0.6"/>
      <site name="gnss_antenna" pos="0.3 0 0.8"/>
    </body>
  </worldbody>
</mujoco>"""
OPEN_SPOT = (0.0, 0.0)
WALL_SPOT = (50.0, 0.0)  # antenna at x = 50.3, wall face at x = 51
RATE = 10.0


@pytest.fixture(scope="module")
def yard():
    model = mujoco.MjModel.from_xml_string(YARD_XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    class_id = np.full(model.ngeom, CLASS_IDS["robot"], dtype=np.int16)
    class_id[model.geom("floor").id] = CLASS_IDS["ground"]
    class_id[model.geom("wall").id] = CLASS_IDS["wall"]
    semantics = GeomSemantics(class_id, class_id == CLASS_IDS["ground"])
    # Built with the robot in the scene: the receiver must still ignore its own mast.
    raycaster = Raycaster.from_model(model, data, semantics, exclude_robot=False)
    return model, data, semantics, raycaster


def place(yard, spot: tuple[float, float]) -> mujoco.MjData:
    model = yard[0]
    data = mujoco.MjData(model)
    data.mocap_pos[0] = (spot[0], spot[1], 0.3)
    mujoco.mj_forward(model, data)
    return data


def receiver(yard, seed: int = 0, sky: bool = False, **changes) -> Gnss:
    model, _, semantics, raycaster = yard
    config = dataclasses.replace(GnssConfig(), **changes)
    rng = np.random.default_rng(seed)
    return Gnss(config, model, semantics, LocalFrame(), rng, raycaster if sky else None)


def run(gnss: Gnss, data: mujoco.MjData, count: int, start: float = 0.0) -> list[NavSatFix]:
    fixes = []
    for index in range(count):
        data.time = start + index / RATE
        fixes.append(gnss.sample(data))
    return fixes


def errors(fixes: list[NavSatFix], data: mujoco.MjData, site: int) -> np.ndarray:
    truth = data.site_xpos[site]
    return np.array([(fix.x, fix.y, fix.z) for fix in fixes]) - truth


@pytest.mark.parametrize(
    ("corrections", "status", "horizontal_rms"),
    [
        ("none", FixStatus.SPS, 1.5),
        ("dgps", FixStatus.DGPS, 0.4),
        ("rtk", FixStatus.RTK_FIXED, 0.01),
    ],
)
def test_horizontal_and_vertical_rms_per_mode(yard, corrections, status, horizontal_rms):
    data = place(yard, OPEN_SPOT)
    gnss = receiver(yard, corrections=corrections, correlation_time_s=0.5)
    fixes = run(gnss, data, 5000)
    assert all(fix.status == status for fix in fixes)
    error = errors(fixes, data, gnss.site_id)
    rms_horizontal = math.sqrt(np.mean(error[:, 0] ** 2 + error[:, 1] ** 2))
    rms_vertical = math.sqrt(np.mean(error[:, 2] ** 2))
    assert rms_horizontal == pytest.approx(horizontal_rms, rel=0.15)
    assert rms_vertical == pytest.approx(1.7 * horizontal_rms, rel=0.15)
    covariance = fixes[0].position_covariance
    assert covariance[0, 0] + covariance[1, 1] == pytest.approx(horizontal_rms**2, rel=0.05)


def test_rtk_float_rms_under_a_wall(yard):
    data = place(yard, WALL_SPOT)
    gnss = receiver(yard, sky=True, correlation_time_s=0.5, multipath_m=0.0)
    fixes = run(gnss, data, 3000)
    assert all(fix.status == FixStatus.RTK_FLOAT for fix in fixes)
    error = errors(fixes, data, gnss.site_id)
    assert math.sqrt(np.mean(error[:, 0] ** 2 + error[:, 1] ** 2)) == pytest.approx(0.2, rel=0.15)


def test_correlation_time_as_configured(yard):
    data = place(yard, OPEN_SPOT)
    gnss = receiver(yard, corrections="none", correlation_time_s=2.0, correlated_share=0.7)
    error = errors(run(gnss, data, 12000), data, gnss.site_id)[:, :2]
    error = error / error.std(axis=0)
    lags = np.arange(1, 21)  # 0.1 .. 2 s
    correlation = np.array([np.mean(error[:-lag] * error[lag:]) for lag in lags])
    slope, intercept = np.polyfit(lags / RATE, np.log(correlation), 1)
    assert -1.0 / slope == pytest.approx(2.0, rel=0.15)
    assert math.exp(intercept) == pytest.approx(0.7, abs=0.07)  # the correlated share
    # Fixes wander: consecutive errors are close, unlike independent jitter.
    assert np.mean(error[1:] * error[:-1]) > 0.6


def test_rtk_drops_to_float_under_a_wall_and_reacquires(yard):
    model = yard[0]
    gnss = receiver(yard, sky=True, reacquire_s=5.0)
    open_fixes = run(gnss, place(yard, OPEN_SPOT), 20)
    assert all(fix.status == FixStatus.RTK_FIXED for fix in open_fixes)
    assert open_fixes[0].sky_blocked_share == 0.0  # the robot's own mast never counts
    under = run(gnss, place(yard, WALL_SPOT), 50, start=2.0)
    assert all(fix.status == FixStatus.RTK_FLOAT for fix in under)
    assert under[0].sky_blocked_share > 0.3
    # Back in the open: float until the sky has been clear for reacquire_s, then fixed.
    back = run(gnss, place(yard, OPEN_SPOT), 80, start=7.0)
    statuses = np.array([fix.status for fix in back])
    times = np.array([fix.stamp for fix in back])
    assert np.all(statuses[times < 12.0 - 1e-9] == FixStatus.RTK_FLOAT)
    assert np.all(statuses[times >= 12.0 - 1e-9] == FixStatus.RTK_FIXED)
    assert model.ngeom == 4


def test_no_fix_during_a_scheduled_outage(yard):
    data = place(yard, OPEN_SPOT)
    gnss = receiver(yard, outages=((3.0, 5.0),), reacquire_s=2.0)
    fixes = run(gnss, data, 100)
    for fix in fixes:
        if 3.0 <= fix.stamp < 5.0:
            assert fix.status == FixStatus.NO_FIX
            assert math.isnan(fix.latitude) and math.isnan(fix.x)
        elif fix.stamp < 3.0 or fix.stamp >= 7.0 - 1e-9:
            assert fix.status == FixStatus.RTK_FIXED
        else:
            assert fix.status == FixStatus.RTK_FLOAT


def test_beyond_the_base_range_rtk_degrades_to_dgps(yard):
    data = place(yard, OPEN_SPOT)
    far = receiver(yard, base_position_m=(1600.0, 0.0, 0.0))
    near = receiver(yard, base_position_m=(1000.0, 0.0, 0.0))
    assert far.sample(data).status == FixStatus.DGPS
    fix = near.sample(data)
    assert fix.status == FixStatus.RTK_FIXED
    # 1 cm + 1 ppm of 1 km.
    horizontal = math.sqrt(fix.position_covariance[0, 0] + fix.position_covariance[1, 1])
    assert horizontal == pytest.approx(0.011, rel=0.01)


def test_latitude_longitude_round_trip_through_utm(yard):
    data = place(yard, (120.0, -80.0))
    frame = LocalFrame()
    fixes = run(receiver(yard), data, 10)
    for fix in fixes:
        x, y = frame.to_local(fix.latitude, fix.longitude)
        assert float(x) == pytest.approx(fix.x, abs=1e-3)
        assert float(y) == pytest.approx(fix.y, abs=1e-3)
    true_lat, true_lon = frame.to_latlon(data.site_xpos[0][0], data.site_xpos[0][1])
    assert fixes[0].latitude == pytest.approx(float(true_lat), abs=1e-6)  # ~10 cm
    assert fixes[0].longitude == pytest.approx(float(true_lon), abs=1e-6)
    assert fixes[0].altitude == pytest.approx(data.site_xpos[0][2], abs=0.1)


def test_deterministic_for_a_seed(yard):
    data = place(yard, WALL_SPOT)
    first = run(receiver(yard, seed=4, sky=True), data, 30)
    second = run(receiver(yard, seed=4, sky=True), data, 30)
    other = run(receiver(yard, seed=5, sky=True), data, 30)
    assert [fix.x for fix in first] == [fix.x for fix in second]
    assert [fix.x for fix in first] != [fix.x for fix in other]


def forest(seed: int = 3, count: int = 120) -> tuple[mujoco.MjModel, Raycaster]:
    """Primitives of every kind, sizes and heights scattered over 60 m x 60 m, and a floor."""
    rng = np.random.default_rng(seed)
    kinds = ("sphere", "capsule", "ellipsoid", "cylinder", "box")
    geoms = ['<geom name="floor" type="plane" size="0 0 1"/>', '<site name="gnss_antenna"/>']
    for index in range(count):
        x, y = rng.uniform(-30.0, 30.0, 2)
        z = rng.uniform(0.0, 8.0)
        size = " ".join(f"{value:.3f}" for value in rng.uniform(0.1, 2.0, 3))
        euler = " ".join(f"{value:.3f}" for value in rng.uniform(-1.0, 1.0, 3))
        geoms.append(
            f'<geom name="g{index}" type="{kinds[index % 5]}" size="{size}" '
            f'pos="{x:.3f} {y:.3f} {z:.3f}" euler="{euler}"/>'
        )
    model = mujoco.MjModel.from_xml_string(
        f"<mujoco><worldbody>{''.join(geoms)}</worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, Raycaster.from_model(model, data, raycaster_semantics(model))


def raycaster_semantics(model: mujoco.MjModel) -> GeomSemantics:
    """Geom 0 the ground, every other geom a tree."""
    class_id = np.full(model.ngeom, CLASS_IDS["tree"], dtype=np.int16)
    class_id[0] = CLASS_IDS["ground"]
    return GeomSemantics(class_id, class_id == CLASS_IDS["ground"])


def test_sky_rays_meet_only_reachable_primitives_with_the_same_hits():
    model, raycaster = forest()
    config = GnssConfig()
    rng = np.random.default_rng(0)
    semantics = raycaster_semantics(model)
    directions = Gnss(config, model, semantics, LocalFrame(), rng, raycaster).sky_directions
    sky = SkyScene(raycaster, config.elevation_mask, config.sky_ray_length_m)
    antenna, kept, blocked = np.array([0.0, 0.0, 0.8]), [], []
    for step in range(400):
        if step % 50 == 0:  # jump somewhere else, then walk
            antenna = np.array([*rng.uniform(-25.0, 25.0, 2), rng.uniform(0.3, 3.0)])
        antenna = antenna + rng.normal(0.0, [0.2, 0.2, 0.01])
        origins = np.broadcast_to(antenna, directions.shape)
        full = raycaster.cast(origins, directions)
        scene = sky.around(antenna)
        culled = scene.cast(origins, directions)
        counted = full.distance <= config.sky_ray_length_m
        assert np.array_equal(culled.distance <= config.sky_ray_length_m, counted)
        assert np.array_equal(culled.distance[counted], full.distance[counted])
        assert np.array_equal(culled.geom_id[counted], full.geom_id[counted])
        kept.append(len(scene.exact.primitives))
        blocked.append(counted.mean())
    assert 0.02 < np.mean(blocked) < 0.9  # the test sees both open and blocked sky
    assert np.mean(kept) < 0.6 * len(raycaster.exact.primitives)


def test_config_errors_name_the_field():
    with pytest.raises(InputError, match="outages"):
        from_mapping(GnssConfig, {"outages": [[5.0, 2.0]]}, where="gnss")
    with pytest.raises(InputError, match="rate_hz"):
        from_mapping(GnssConfig, {"rate_hz": 20}, where="gnss")
    config = from_mapping(GnssConfig, {"outages": [[1, 2], [5, 6.5]], "elevation_mask": 10})
    assert config.outages == ((1.0, 2.0), (5.0, 6.5))
    assert config.elevation_mask == pytest.approx(math.radians(10))
