"""Routes: CSV parsing, resampling, follow_reverse, recover_route, inline waypoints, bad inputs."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from husky_sim.config import from_mapping
from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame
from husky_sim.planning.routes import (
    RouteConfig,
    load_route,
    read_route_csv,
    recover_route,
    resample_route,
    reverse_route,
)

REPOSITORY = Path(__file__).resolve().parents[1]
CAMPUS_LOOP = REPOSITORY / "worlds" / "routes" / "campus_loop.csv"
FRAME = LocalFrame()


def _write(tmp_path: Path, text: str, name: str = "route.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _latlon_east(metres: list[float]) -> list[tuple[float, float]]:
    latitudes, longitudes = FRAME.to_latlon(np.asarray(metres), np.zeros(len(metres)))
    return list(zip(latitudes.tolist(), longitudes.tolist(), strict=True))


def test_plain_columns_are_found_case_insensitively_among_extra_columns(tmp_path: Path) -> None:
    rows = "\n".join(
        f"{i},{lat:.9f},x,{lon:.9f}" for i, (lat, lon) in enumerate(_latlon_east([0, 1, 2]))
    )
    path = _write(tmp_path, " Seq, LATITUDE ,note,Longitude\n" + rows + "\n")
    latitudes, longitudes = read_route_csv(path)
    x, y = FRAME.to_local(latitudes, longitudes)
    np.testing.assert_allclose(x, [0.0, 1.0, 2.0], atol=1e-3)
    np.testing.assert_allclose(y, 0.0, atol=1e-3)


def test_rosbag_field_columns_and_plain_names_preferred(tmp_path: Path) -> None:
    points = _latlon_east([0, 5])
    rosbag = "%time,field.latitude,field.longitude\n" + "".join(
        f"{i},{lat},{lon}\n" for i, (lat, lon) in enumerate(points)
    )
    assert len(read_route_csv(_write(tmp_path, rosbag))[0]) == 2
    both = "field.latitude,field.longitude,latitude,longitude\n" + "".join(
        f"0,0,{lat},{lon}\n" for lat, lon in points
    )
    latitudes, _ = read_route_csv(_write(tmp_path, both, "both.csv"))
    assert latitudes[0] == pytest.approx(points[0][0])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("lat,lon\n38.27,-0.68\n38.28,-0.68\n", r"no latitude column \(expected 'latitude' or"),
        ("latitude,longitude\n38.27,-0.68\n", "expected at least 2 route points, got 1"),
        ("latitude,longitude\n38.27,-0.68\nnan,-0.68\n", "row 3, latitude: expected a finite"),
        (
            "latitude,longitude\n38.27,-0.68\n38.27,abc\n",
            "row 3, longitude: expected a number, got 'abc'",
        ),
        ("latitude,longitude\n38.27,-0.68\n38.27\n", "row 3: expected 2 columns, got 1"),
        ("", "empty route file"),
        ("a.latitude,b.latitude,longitude\n1,2,3\n", "several latitude columns"),
    ],
)
def test_bad_csv_is_one_line_input_error_naming_the_file(
    tmp_path: Path, text: str, message: str
) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(InputError, match=message) as raised:
        read_route_csv(path)
    assert str(path) in str(raised.value) and "\n" not in str(raised.value)


def test_points_far_from_the_reference_are_rejected(tmp_path: Path) -> None:
    path = _write(tmp_path, "latitude,longitude\n38.2749,-0.6856\n39.0,-0.6856\n")
    with pytest.raises(
        InputError, match=r"point 1 is 80\.\d km from the reference .* within 50 km"
    ):
        load_route(RouteConfig(csv=str(path)), FRAME)
    with pytest.raises(InputError, match="route.waypoints_xy: point 0 is 60.0 km"):
        load_route(RouteConfig(waypoints_xy=((60_000.0, 0.0),)), FRAME)
    with pytest.raises(InputError, match="not a valid UTM latitude"):
        load_route(RouteConfig(waypoints_latlon=((95.0, 0.0),)), FRAME)
    with pytest.raises(InputError, match="route file not found"):
        load_route(RouteConfig(csv=str(tmp_path / "missing.csv")), FRAME)


def test_resample_keeps_a_minimum_spacing_and_the_end_point() -> None:
    line = np.column_stack([np.arange(0.0, 10.01, 0.25), np.zeros(41)])
    np.testing.assert_array_equal(resample_route(line, 1.0)[:, 0], np.arange(11.0))
    # Ends 0.25 m after the last kept point: the end replaces it (spacing stays >= half).
    np.testing.assert_array_equal(resample_route(line[:38], 1.0)[-3:, 0], [7.0, 8.0, 9.25])
    # Ends 0.75 m after it: the end is appended.
    np.testing.assert_array_equal(resample_route(line[:40], 1.0)[-3:, 0], [8.0, 9.0, 9.75])
    np.testing.assert_array_equal(resample_route(line, 0.0), line)


def test_reverse_and_recover() -> None:
    points = np.column_stack([np.arange(6.0), np.zeros(6)])
    np.testing.assert_array_equal(reverse_route(points)[:, 0], [5, 4, 3, 2, 1, 0])
    np.testing.assert_array_equal(recover_route(points, (2.9, 0.4))[:, 0], [3, 4, 5])
    # Past point 3 towards 4: resume at 4 instead of turning back.
    np.testing.assert_array_equal(recover_route(points, (3.2, 0.1))[:, 0], [4, 5])
    loop = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [0.0, 5.0], [0.0, 0.01]])
    assert len(recover_route(loop, (0.0, 0.005))) == 5  # at a closed loop's start: the whole loop


def test_inline_waypoints_in_xy_and_latlon() -> None:
    xy = load_route(RouteConfig(waypoints_xy=((0.0, 0.0), (3.0, 4.0))), FRAME)
    assert xy.length == pytest.approx(5.0)
    latlon = load_route(RouteConfig(waypoints_latlon=tuple(_latlon_east([0, 10]))), FRAME)
    np.testing.assert_allclose(latlon.waypoints, [[0.0, 0.0], [10.0, 0.0]], atol=1e-3)
    np.testing.assert_allclose(latlon.latitudes, [p[0] for p in _latlon_east([0, 10])], atol=1e-9)
    reverse = load_route(
        RouteConfig(waypoints_xy=((0.0, 0.0), (3.0, 4.0)), follow_reverse=True), FRAME
    )
    np.testing.assert_array_equal(reverse.waypoints, [[3.0, 4.0], [0.0, 0.0]])
    with pytest.raises(InputError, match="recover_route: needs the robot's position"):
        load_route(RouteConfig(waypoints_xy=((0.0, 0.0), (1.0, 0.0)), recover_route=True), FRAME)
    with pytest.raises(InputError, match="expected one of csv, waypoints_xy or waypoints_latlon"):
        load_route(RouteConfig(), FRAME)


def test_route_config_from_yaml_mapping() -> None:
    config = from_mapping(
        RouteConfig,
        {"csv": "routes/campus_loop.csv", "sampling_distance": 1.2, "follow_reverse": True},
        where="route",
    )
    assert (config.sampling_distance, config.follow_reverse) == (1.2, True)
    with pytest.raises(InputError, match=r"^route\.waypoints_xy: expected only one of csv"):
        from_mapping(RouteConfig, {"csv": "a.csv", "waypoints_xy": [[0, 0], [1, 1]]}, where="route")
    with pytest.raises(InputError, match=r"route\.sampling_distance: expected a non-negative"):
        from_mapping(RouteConfig, {"sampling_distance": -1}, where="route")
    with pytest.raises(InputError, match=r"route\.waypoints_xy\[1\]: expected 2"):
        from_mapping(RouteConfig, {"waypoints_xy": [[0, 0], [1]]}, where="route")


def test_campus_loop_is_a_173_metre_closed_loop_with_irregular_noisy_fixes() -> None:
    latitudes, longitudes = read_route_csv(CAMPUS_LOOP)
    x, y = FRAME.to_local(latitudes, longitudes)
    raw = np.column_stack([x, y])
    steps = np.linalg.norm(np.diff(raw, axis=0), axis=1)
    assert len(raw) > 2000  # 10 Hz over ~4 minutes
    assert steps.min() < 0.02 and steps.max() > 0.1  # standstills and fast stretches
    route = load_route(RouteConfig(csv=str(CAMPUS_LOOP), sampling_distance=1.2), FRAME)
    spacing = np.linalg.norm(np.diff(route.waypoints, axis=0), axis=1)
    assert route.length == pytest.approx(173.0, abs=1.0)
    assert spacing[:-1].min() >= 1.2 and spacing.max() < 1.4 and spacing[-1] >= 0.6
    assert math.dist(route.waypoints[0], route.waypoints[-1]) < 0.1  # closed
    assert np.hypot(*route.waypoints.T).min() > 3.0  # clear of the base station at the origin
    middle = route.waypoints[len(route.waypoints) // 2]
    recovered = load_route(
        RouteConfig(csv=str(CAMPUS_LOOP), sampling_distance=1.2, recover_route=True),
        FRAME,
        position=(float(middle[0]) + 0.2, float(middle[1])),
    )
    assert len(route.waypoints) // 2 <= len(recovered.waypoints) <= len(route.waypoints) // 2 + 2
    assert (
        load_route(RouteConfig(csv="campus_loop.csv"), FRAME, base_dir=CAMPUS_LOOP.parent).length
        > 170
    )


def test_campus_loop_is_what_the_generator_script_writes(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location(
        "make_route", REPOSITORY / "scripts" / "make_route.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rng = np.random.default_rng(173)
    curve = module.loop_shape()
    times, distances = module.drive(rng)
    out = tmp_path / "loop.csv"
    module.write_csv(out, times, module.recorded_positions(rng, curve, distances), rng)
    assert out.read_text(encoding="utf-8") == CAMPUS_LOOP.read_text(encoding="utf-8")


def test_interpolate_route_spacing_and_ends():
    from husky_sim.planning.routes import interpolate_route

    points = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]])
    dense = interpolate_route(points, 2.0)
    steps = np.hypot(*np.diff(dense, axis=0).T)
    assert np.allclose(dense[0], [0, 0]) and np.allclose(dense[-1], [10, 5])
    assert steps.max() <= 2.0 + 1e-9 and len(dense) == 9
    assert np.allclose(interpolate_route(points[:1], 2.0), points[:1])
