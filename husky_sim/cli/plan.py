"""`husky-sim plan`: a global path over the OSM roads, printed and written as CSV and PNG.

The goal is a building name, local x, y metres or a latitude/longitude; the start is a building
name or local x, y (default 0,0, the map's reference). Output: `global_path.csv` (latitude,
longitude, the route format the follower reads) and `route.png` (the path over the map).

The parser needs nothing heavy (`husky-sim --help` answers at once): the road graph, networkx
and matplotlib are imported when a plan is made.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from husky_sim.errors import InputError
from husky_sim.resources import worlds_dir

DEFAULT_OSM = worlds_dir() / "campus" / "campus.osm"
DEFAULT_OUT = Path("runs") / "plan"
# RoadGraphConfig().max_snap_distance_m, stated here so the parser needs no road graph
# (tests/test_cli.py checks that the two agree).
DEFAULT_MAX_SNAP_M = 30.0


def add_plan_parser(verbs) -> argparse.ArgumentParser:
    """Register the `plan` verb on an argparse subparsers object; returns its parser."""
    plan = verbs.add_parser("plan", help="plan a global path over the OSM roads (CSV + PNG)")
    plan.add_argument(
        "--osm", default=str(DEFAULT_OSM), help=f"OSM XML file (default {DEFAULT_OSM})"
    )
    add_goal_arguments(plan)
    plan.add_argument(
        "--max-snap",
        type=float,
        default=DEFAULT_MAX_SNAP_M,
        help=f"farthest start/goal from a road (m, default {DEFAULT_MAX_SNAP_M:g})",
    )
    plan.add_argument(
        "--out", default=str(DEFAULT_OUT), help=f"output folder (default {DEFAULT_OUT}/)"
    )
    return plan


def add_goal_arguments(parser: argparse.ArgumentParser) -> None:
    """--to NAME | --to-xy X,Y | --to-lat LAT --to-lon LON, and --from NAME|X,Y."""
    goal = parser.add_mutually_exclusive_group(required=True)
    goal.add_argument("--to", metavar="NAME", help="goal building name")
    goal.add_argument("--to-xy", metavar="X,Y", help="goal in local metres (x east, y north)")
    goal.add_argument(
        "--to-lat", type=float, metavar="LAT", help="goal latitude (deg), with --to-lon"
    )
    parser.add_argument("--to-lon", type=float, metavar="LON", help="goal longitude (deg)")
    parser.add_argument(
        "--from",
        dest="origin",
        default="0,0",
        metavar="NAME|X,Y",
        help="start: building name or local X,Y metres (default 0,0, the reference)",
    )


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan, print length and node count, write global_path.csv and route.png; 0 on success.
    Bad input raises InputError."""
    from husky_sim.maps.osm import load_osm
    from husky_sim.planning.roadgraph import build_road_graph, snap_target, write_path_csv
    from husky_sim.recording.map_plot import plot_map

    if not (math.isfinite(args.max_snap) and args.max_snap > 0):
        raise InputError(f"--max-snap: expected a positive number of metres, got {args.max_snap}")
    osm_map = load_osm(args.osm)
    road_graph = build_road_graph(osm_map)
    goal_target, goal_text = resolve_goal(args, osm_map.frame)
    origin_target = parse_target(args.origin, "--from")
    origin = snap_target(road_graph, osm_map, origin_target, args.max_snap, "origin")
    goal = snap_target(road_graph, osm_map, goal_target, args.max_snap, "goal")
    path = road_graph.path_between(origin, goal)
    out_dir = Path(args.out)
    csv_path = write_path_csv(path, out_dir / "global_path.csv")
    origin_text = args.origin if isinstance(origin_target, str) else xy_text(origin_target)
    png_path = plot_map(
        osm_map, out_dir / "route.png", path=path, title=f"{origin_text} -> {goal_text}"
    )
    print(f"route           {origin_text} -> {goal_text}")
    print(f"length          {path.length_m:.1f} m")
    print(f"nodes           {path.node_count}")
    print(
        f"snap            origin {origin.distance_m:.1f} m, goal {goal.distance_m:.1f} m off-road"
    )
    print(f"outputs         {csv_path}, {png_path}")
    return 0


def resolve_goal(args: argparse.Namespace, frame) -> tuple[str | tuple[float, float], str]:
    """The goal as snap_target takes it and as printed."""
    if args.to_lon is not None and args.to_lat is None:
        raise InputError("--to-lon: only with --to-lat")
    if args.to is not None:
        return args.to, args.to
    if args.to_xy is not None:
        xy = _xy(args.to_xy, "--to-xy")
        return xy, xy_text(xy)
    if args.to_lon is None:
        raise InputError("--to-lon: required with --to-lat")
    for name, value, limit in (("--to-lat", args.to_lat, 90.0), ("--to-lon", args.to_lon, 180.0)):
        if not (math.isfinite(value) and abs(value) <= limit):
            raise InputError(f"{name}: expected degrees in [-{limit:g}, {limit:g}], got {value}")
    x, y = frame.to_local(args.to_lat, args.to_lon)
    return (float(x), float(y)), f"({args.to_lat:.6f}, {args.to_lon:.6f})"


def parse_target(text: str, name: str) -> str | tuple[float, float]:
    """A building name, or local (x, y) metres when `text` looks like numbers X,Y."""
    if "," in text:
        return _xy(text, name)
    if not text.strip():
        raise InputError(f"{name}: expected a building name or X,Y metres, got {text!r}")
    return text


def _xy(text: str, name: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(part) for part in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or not all(math.isfinite(value) for value in values):
        raise InputError(
            f"{name}: expected X,Y in metres (two comma-separated numbers), got {text!r}"
        )
    return values[0], values[1]


def xy_text(xy: tuple[float, float]) -> str:
    return f"({xy[0]:.1f}, {xy[1]:.1f}) m"
