"""Benchmark of the ray-cast OS1-128: median scan time per column count on a cluttered world.

The world stands in for obstacle_course: a 256x256 heightfield terrain of 100 m x 100 m and
~300 obstacles (boxes, cylinders, spheres, capsules), a box robot with a `lidar` site 0.7 m up,
driving at 1 m/s while turning at 0.5 rad/s (so sweep motion is on).

    .venv/bin/python scripts/bench_lidar.py [--runs 15] [--obstacles 300] [--cells 256] [--json]
    .venv/bin/python scripts/bench_lidar.py --world worlds/obstacle_course.yaml [--tessellated]

With --world the scene is the project's own world (built by husky_sim.sim.world) with the Husky
at the origin, driving the same twist.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import mujoco
import numpy as np

from husky_sim.sensors.lidar import Lidar, LidarConfig
from husky_sim.sensors.raycast import Raycaster
from husky_sim.sim.semantics import CLASS_IDS, GeomSemantics


def bench_world_xml(rng: np.random.Generator, obstacles: int, cells: int) -> str:
    """MJCF of the benchmark world; obstacle positions from `rng`; cells 0: a flat plane."""
    x, y = np.meshgrid(np.linspace(0, 6 * np.pi, cells), np.linspace(0, 6 * np.pi, cells))
    heights = 0.5 + 0.25 * np.sin(x) * np.cos(0.7 * y) + 0.05 * rng.random((cells, cells))
    elevation = " ".join(f"{value:.4f}" for value in heights.ravel())
    geoms = []
    for index in range(obstacles):
        px, py = rng.uniform(-45, 45, 2)
        if np.hypot(px, py) < 3.0:
            continue
        kind = ("box", "cylinder", "sphere", "capsule")[index % 4]
        size = {
            "box": f"{rng.uniform(0.2, 1.5):.2f} {rng.uniform(0.2, 1.5):.2f} 1.0",
            "cylinder": f"{rng.uniform(0.1, 0.6):.2f} 1.5",
            "sphere": f"{rng.uniform(0.3, 1.0):.2f}",
            "capsule": f"{rng.uniform(0.1, 0.4):.2f} 0.8",
        }[kind]
        geoms.append(
            f'<geom name="obstacle_{index}" type="{kind}" size="{size}" '
            f'pos="{px:.2f} {py:.2f} 1.2" euler="0 0 {rng.uniform(0, 180):.1f}"/>'
        )
    if cells:
        asset = f"""<asset><hfield name="terrain" nrow="{cells}" ncol="{cells}"
            size="50 50 1 0.5" elevation="{elevation}"/></asset>"""
        ground = '<geom name="terrain" type="hfield" hfield="terrain"/>'
    else:
        asset, ground = "", '<geom name="terrain" type="plane" size="50 50 1" pos="0 0 0.5"/>'
    return f"""
<mujoco>
  {asset}
  <worldbody>
    {ground}
    {"".join(geoms)}
    <body name="robot" pos="0 0 1.2">
      <freejoint/>
      <geom name="chassis" type="box" size="0.5 0.33 0.2" mass="50"/>
      <site name="lidar" pos="0 0 0.5"/>
    </body>
  </worldbody>
</mujoco>"""


def _busy_jiffies() -> tuple[int, int]:
    """(busy CPU ticks of the whole machine, CPU ticks of this process), from /proc."""
    with open("/proc/stat", encoding="ascii") as handle:
        values = [int(value) for value in handle.readline().split()[1:]]
    with open("/proc/self/stat", encoding="ascii") as handle:
        fields = handle.read().rsplit(")", 1)[1].split()
    return sum(values) - values[3] - values[4], int(fields[11]) + int(fields[12])


def timed_scans(
    lidar: Lidar, data: mujoco.MjData, runs: int, quiet: bool, batch: int = 4
) -> tuple[list[float], int]:
    """Scan times (ms); with `quiet`, only batches in which no other process used a CPU tick.

    The machine is shared with other jobs: their load doubles the time of a 2-thread Embree
    cast. Returns the times and how many batches were thrown away (200: gave up waiting, the
    times are contended ones).
    """
    times: list[float] = []
    rejected = 0
    while len(times) < runs:
        machine_before, own_before = _busy_jiffies()
        batch_times = []
        for _ in range(batch):
            start = time.perf_counter()
            lidar.sample(data)
            batch_times.append(1e3 * (time.perf_counter() - start))
        machine_after, own_after = _busy_jiffies()
        others = (machine_after - machine_before) - (own_after - own_before)
        if quiet and others > 0 and rejected < 200:  # past 200: keep contended times
            rejected += 1
            time.sleep(0.05)
            continue
        times.extend(batch_times)
    return times, rejected


def semantics_for(model: mujoco.MjModel) -> GeomSemantics:
    """Terrain = ground (traversable), robot = robot, the rest = box obstacles."""
    class_id = np.full(model.ngeom, CLASS_IDS["box"], dtype=np.int16)
    class_id[model.geom("terrain").id] = CLASS_IDS["ground"]
    class_id[model.geom("chassis").id] = CLASS_IDS["robot"]
    return GeomSemantics(class_id, class_id == CLASS_IDS["ground"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15)
    parser.add_argument("--obstacles", type=int, default=300)
    parser.add_argument("--cells", type=int, default=256, help="heightfield side; 0: plane")
    parser.add_argument("--world", help="a world YAML instead of the synthetic world")
    parser.add_argument(
        "--quiet", action="store_true", help="keep only scans during which nothing else ran"
    )
    parser.add_argument(
        "--tessellated",
        action="store_true",
        help="tessellate the primitives at 3 mm (the scene before exact primitives)",
    )
    parser.add_argument("--json", action="store_true")
    arguments = parser.parse_args()
    rng = np.random.default_rng(0)
    if arguments.world:
        from husky_sim.sim.world import build_world
        from husky_sim.sim.world_config import load_world

        model, semantics = build_world(load_world(arguments.world)).compile()
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    else:
        xml = bench_world_xml(rng, arguments.obstacles, arguments.cells)
        model = mujoco.MjModel.from_xml_string(xml)
        semantics = semantics_for(model)
        data = mujoco.MjData(model)
    data.qvel[:6] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.5]
    mujoco.mj_forward(model, data)
    start = time.perf_counter()
    raycaster = Raycaster.from_model(
        model, data, semantics, exact_primitives=not arguments.tessellated
    )
    build_ms = 1e3 * (time.perf_counter() - start)
    results: dict[str, object] = {
        "scene_build_ms": round(build_ms, 1),
        "triangles": raycaster.triangle_count,
        "exact_primitives": len(raycaster.exact.primitives),
        "lidar_scan_ms": {},
        "lidar_scan_min_ms": {},
        "rejected_batches": {},
        "points": {},
    }
    for columns in (512, 1024, 2048):
        config = LidarConfig(columns=columns)
        lidar = Lidar(config, model, semantics, rng, raycaster)
        lidar.sample(data)
        times, rejected = timed_scans(lidar, data, arguments.runs, arguments.quiet)
        cloud = lidar.sample(data)
        results["lidar_scan_ms"][str(columns)] = round(statistics.median(times), 2)
        results["lidar_scan_min_ms"][str(columns)] = round(min(times), 2)
        results["rejected_batches"][str(columns)] = rejected
        results["points"][str(columns)] = int(cloud.points.size)
    if arguments.json:
        print(json.dumps(results))
        return
    print(
        f"scene: {results['triangles']} triangles, {results['exact_primitives']} exact "
        f"primitives, built in {build_ms:.0f} ms"
    )
    for columns, median in results["lidar_scan_ms"].items():
        points = results["points"][columns]
        fastest = results["lidar_scan_min_ms"][columns]
        print(
            f"{columns:>5} x 128: {median:6.2f} ms median (min {fastest:.2f}) of "
            f"{arguments.runs}, {points} points"
        )


if __name__ == "__main__":
    main()
