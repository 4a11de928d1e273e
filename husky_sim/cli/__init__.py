"""`husky-sim`: the command line. Thin: parses, calls the library, prints.

Exit codes for every verb: 0 success, 1 the run finished but the mission/check failed,
2 invalid input or environment (one line naming the field and the value, no traceback),
130 interrupted (Ctrl-C; a run still writes its outputs).

Worlds and scenarios are a YAML path or the name of a built-in (`husky-sim worlds` lists them).
Building the parser imports nothing heavy, so `--help` and input errors answer at once: each
verb imports what it runs.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from dataclasses import replace
from pathlib import Path

from husky_sim import __version__
from husky_sim.cli.course import add_course_parser
from husky_sim.cli.perception import COLUMNS, add_perception_parsers
from husky_sim.cli.plan import DEFAULT_MAX_SNAP_M, add_goal_arguments, add_plan_parser
from husky_sim.errors import InputError

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130
# husky_sim.sensors.lidar_models.MODEL_NAMES (stated here: the parser imports nothing heavy)
LIDAR_MODELS = ("OS1-64", "OS1-128", "OS0-128", "VLP-16", "HDL-32E", "HDL-64E")
EXPERIMENTS = ("controllers", "route", "campus", "obstacles", "courses", "sensors")
CONTROLLER_MODES = ("kinematic", "physics")
OBSTACLE_MODES = ("stop_and_plan", "continuous")  # husky_sim.experiments.obstacles.MODES
COURSE_DIFFICULTIES = ("easy", "medium", "hard")  # husky_sim.courses.config


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as exit code 2 with one line (argparse's default code)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_INVALID, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="husky-sim",
        description="A headless MuJoCo simulation of a Clearpath Husky A200 and its autonomous "
        "navigation stack (GNSS-RTK, IMU, OS1-128 LiDAR, CNN traversability, RRT).",
        epilog="Exit codes: 0 success, 1 the run finished but the mission failed, 2 invalid "
        "input or environment, 130 interrupted. Worlds and scenarios: a YAML path or a built-in "
        "name (husky-sim worlds).",
    )
    parser.add_argument("--version", action="version", version=f"husky-sim {__version__}")
    verbs = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)

    run = verbs.add_parser(
        "run", help="run a scenario headless (default: navigating the obstacle course)"
    )
    run.add_argument(
        "scenario",
        nargs="?",
        help="scenario: name or path (default obstacle_navigation; see `husky-sim worlds`)",
    )
    run.add_argument(
        "--duration", type=float, help="simulated seconds (overrides the scenario's duration)"
    )
    _add_output_options(run)
    _add_set_option(run)
    _add_sweep_parser(verbs)

    drive = verbs.add_parser("drive", help="open-loop driving in a world")
    drive.add_argument("--world", required=True, help=WORLD_HELP)
    source = drive.add_mutually_exclusive_group(required=True)
    source.add_argument("--v", type=float, help="forward speed (m/s), with --w and --duration")
    source.add_argument(
        "--commands", help="CSV with columns t, v, w (each row held until the next)"
    )
    drive.add_argument("--w", type=float, default=0.0, help="yaw rate (rad/s)")
    drive.add_argument("--duration", type=float, help="seconds to drive")
    drive.add_argument("--start", default="0,0,0", help="start pose X,Y,YAW_DEG (default 0,0,0)")
    _add_output_options(drive)

    scan = verbs.add_parser("scan", help="one LiDAR scan from a pose, saved as .npz + PNG preview")
    scan.add_argument("--world", required=True, help=WORLD_HELP)
    scan.add_argument("--pose", required=True, help="sensor base pose X,Y,YAW_DEG (local metres)")
    scan.add_argument(
        "--columns", type=int, choices=COLUMNS, help="LiDAR columns (default the model's)"
    )
    scan.add_argument(
        "--lidar", default="OS1-128", choices=LIDAR_MODELS, help="LiDAR model (default OS1-128)"
    )
    scan.add_argument(
        "--mount-height",
        type=float,
        help="sensor height above the ground, m (default the Husky's mount, 0.7)",
    )
    scan.add_argument("--out", default="scan.npz", help="output .npz (PNG preview beside it)")
    scan.add_argument("--seed", type=nonnegative_int, default=0, help="noise seed")

    view = verbs.add_parser("view", help="open the composed world in MuJoCo's interactive viewer")
    view.add_argument("world", help="world: name or path")

    verbs.add_parser("worlds", help="list the built-in worlds and scenarios (name, path, summary)")

    experiment = verbs.add_parser("experiment", help="regenerate a published experiment")
    experiment.add_argument("name", choices=EXPERIMENTS, help="which experiment")
    experiment.add_argument("--out", help="output folder (default runs/experiments/<name>/)")
    experiment.add_argument(
        "--modes",
        help="controllers: kinematic,physics (default both); "
        "obstacles, courses: stop_and_plan,continuous (default both)",
    )
    experiment.add_argument(
        "--scenario",
        help="obstacles, courses: a navigator scenario, name or path (default "
        "obstacle_navigation, course_navigation)",
    )
    experiment.add_argument("--seed", type=nonnegative_int, default=0, help="noise seed")
    experiment.add_argument(
        "--seeds",
        type=positive_int,
        help="obstacles: seeded variants (default 1); courses: how many courses (default 50); "
        "sensors: worlds per held-out sensor set (default 20)",
    )
    experiment.add_argument(
        "--model", help="sensors: traversability model file (default the shipped model)"
    )
    experiment.add_argument(
        "--first-seed",
        type=nonnegative_int,
        default=0,
        help="courses: the first course seed (default 0: the published courses 0-49)",
    )
    experiment.add_argument(
        "--difficulty",
        choices=COURSE_DIFFICULTIES,
        default="medium",
        help="courses: easy, medium or hard (default medium)",
    )
    experiment.add_argument(
        "--jobs",
        type=positive_int,
        help="obstacles, courses: worker processes (default: the cores this may use; 1: in "
        "this process)",
    )

    add_plan_parser(verbs)
    add_course_parser(verbs)
    add_perception_parsers(verbs, _VERBS)
    _add_goto_parser(verbs)

    bench = verbs.add_parser("bench", help="performance figures (medians of several runs)")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument("--repeats", type=positive_int, default=5, help="runs per figure (median)")
    return parser


WORLD_HELP = "world: name or path (see `husky-sim worlds`)"


def _add_goto_parser(verbs: argparse._SubParsersAction) -> None:
    """`goto` (run by husky_sim.cli.goto.cmd_goto)."""
    goto = verbs.add_parser(
        "goto", help="plan over the OSM roads from the GNSS fix and drive there"
    )
    goto.add_argument(
        "--world", default="campus", help="world with an OSM extract: name or path (default campus)"
    )
    add_goal_arguments(goto)
    goto.add_argument(
        "--max-snap",
        type=float,
        default=DEFAULT_MAX_SNAP_M,
        help=f"farthest start/goal from a road (m, default {DEFAULT_MAX_SNAP_M:g})",
    )
    goto.add_argument("--out", help="output folder (default runs/goto-<seed>/)")
    goto.add_argument("--seed", type=nonnegative_int, default=0, help="noise seed")
    goto.add_argument("--no-record", action="store_true", help="do not write run.rrd")


def _add_set_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario setting by its dotted key, e.g. navigator.mode=continuous or "
        "world.scatter[0].count=5 (values as YAML scalars; repeatable)",
    )


def _add_sweep_parser(verbs: argparse._SubParsersAction) -> None:
    """`sweep` (run by husky_sim.sweep.run_sweep)."""
    sweep = verbs.add_parser(
        "sweep",
        help="seeds x a parameter grid over a scenario: parallel or on Ray, resumable, one report",
        epilog="Re-running with the same --out skips the runs already complete. Exit 0: every "
        "run completed (whatever its mission's result); 1: some run failed; 130: interrupted "
        "(the finished runs and the report of them are kept).",
    )
    sweep.add_argument("scenario", help="scenario: name or path (see `husky-sim worlds`)")
    seeds = sweep.add_mutually_exclusive_group()
    seeds.add_argument("--seeds", type=positive_int, help="seeds 0 .. N-1 (default 1: seed 0)")
    seeds.add_argument("--seed-list", help="comma-separated seeds, e.g. 3,7,11")
    _add_set_option(sweep)
    sweep.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a swept setting and its values (repeatable: the cells are the product)",
    )
    sweep.add_argument(
        "--jobs", type=positive_int, help="worker processes (default: the cores this may use)"
    )
    sweep.add_argument(
        "--ray", metavar="ADDRESS", help="run on a Ray cluster: auto, ray://HOST:10001, or local"
    )
    sweep.add_argument("--out", help="sweep folder (default runs/sweep-<scenario>/)")
    sweep.add_argument("--no-record", action="store_true", help="do not write run.rrd")


def _integer_at_least(minimum: int, words: str):
    """An argparse type: an integer >= minimum, else the error 'expected <words>, got ...'."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected {words}, got {text!r}")
        return value

    return parse


nonnegative_int = _integer_at_least(0, "a non-negative integer")  # seeds
positive_int = _integer_at_least(1, "a positive integer")  # counts


def _add_output_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", help="output folder (default runs/<scenario>-<seed>/)")
    parser.add_argument("--seed", type=nonnegative_int, help="seed (overrides the scenario's)")
    parser.add_argument("--no-record", action="store_true", help="do not write run.rrd")


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    args = build_parser().parse_args(argv)
    try:
        return _VERBS[args.verb](args)
    except InputError as error:
        print(f"husky-sim {args.verb}: error: {error}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        print("husky-sim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `husky-sim worlds | head`: the reader left; say nothing more
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except (ImportError, OSError) as error:
        from husky_sim.system import system_library_error

        missing = system_library_error(error)  # a shared object a package could not load
        if missing is None:
            raise
        print(f"husky-sim {args.verb}: error: {missing}", file=sys.stderr)
        return EXIT_INVALID


def _seeded(scenario, seed: int | None):
    if seed is None:
        return scenario
    if seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {seed}")
    return replace(scenario, seed=seed)


def _out_dir(args: argparse.Namespace, scenario) -> Path:
    return Path(args.out) if args.out else Path("runs") / f"{scenario.name}-{scenario.seed}"


def _report(result) -> int:
    """Print a run's summary (husky_sim.results.RunResult); the exit code it stands for."""
    metrics = result.metrics
    print(f"scenario        {metrics.scenario} (seed {metrics.seed})")
    print(f"result          {'success' if metrics.success else 'FAILED'}: {metrics.reason}")
    print(
        f"simulated       {metrics.sim_time_s:.1f} s in {metrics.wall_time_s:.2f} s "
        f"({metrics.real_time_factor:.1f}x real time)"
    )
    print(f"distance        {metrics.distance_m:.2f} m, collisions {metrics.collisions}")
    if metrics.waypoints_total:
        print(
            f"waypoints       {metrics.waypoints_reached}/{metrics.waypoints_total} reached, "
            f"{metrics.waypoints_skipped} skipped"
            + ("" if metrics.false_skips is None else f" ({metrics.false_skips} falsely)")
        )
    if metrics.path_length_ratio is not None:
        print(
            f"vs ground truth path {metrics.path_length_ratio:.2f}x the shortest "
            f"({metrics.shortest_path_m:.1f} m), time {metrics.time_ratio:.2f}x"
            + (
                ""
                if metrics.min_clearance_m is None
                else f", min clearance {metrics.min_clearance_m:.2f} m"
            )
        )
    if metrics.xte_mean_m is not None:
        print(f"cross-track     mean {metrics.xte_mean_m:.3f} m, max {metrics.xte_max_m:.3f} m")
    print(
        f"outputs         {result.out_dir}/ (metrics.json, trajectory.csv"
        f"{', run.rrd' if (result.out_dir / 'run.rrd').exists() else ''})"
    )
    if metrics.reason == "interrupted":
        return EXIT_INTERRUPTED
    return EXIT_OK if result.success else EXIT_FAILED


def _cmd_run(args: argparse.Namespace) -> int:
    from husky_sim.resources import resolve_scenario
    from husky_sim.scenario import DEFAULT_SCENARIO, load_scenario

    path = resolve_scenario(args.scenario, "scenario") if args.scenario else DEFAULT_SCENARIO
    if args.set:
        from husky_sim.api import load_scenario_input
        from husky_sim.sweep import parse_assignment

        overrides = dict(parse_assignment(text) for text in args.set)
        scenario = _seeded(load_scenario_input(path, overrides), args.seed)
    else:
        scenario = _seeded(load_scenario(path), args.seed)
    if args.duration is not None:
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise InputError(
                f"--duration: expected a positive number of seconds, got {args.duration}"
            )
        scenario = replace(scenario, duration=args.duration)
    from husky_sim.api import run

    return _report(run(scenario, out=_out_dir(args, scenario), record=not args.no_record))


def _cmd_sweep(args: argparse.Namespace) -> int:
    from husky_sim.sweep import parse_assignment, parse_grid, run_sweep

    if args.seed_list is not None:
        try:
            seeds = [int(part) for part in args.seed_list.split(",") if part.strip()]
        except ValueError:
            raise InputError(
                f"--seed-list: expected comma-separated integers, got {args.seed_list!r}"
            ) from None
    else:
        seeds = list(range(args.seeds or 1))
    overrides = dict(parse_assignment(text) for text in args.set)
    grid = dict(parse_grid(text) for text in args.grid)
    out = Path(args.out) if args.out else Path("runs") / f"sweep-{Path(args.scenario).stem}"
    result = run_sweep(
        args.scenario,
        out,
        seeds=seeds,
        set=overrides,
        grid=grid,
        jobs=args.jobs,
        ray=args.ray,
        record=not args.no_record,
    )
    print((out / "summary.md").read_text(), end="")
    print(
        f"outputs         {out}/ (runs.csv, summary.md, summary.json, figures; "
        f"{result.executed} run(s) done now, {result.skipped} found complete)"
    )
    if result.interrupted:
        print("husky-sim sweep: interrupted; re-run the same command to finish", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_FAILED if result.failed or result.summary.get("failed") else EXIT_OK


def _parse_floats(text: str, count: int, name: str) -> tuple[float, ...]:
    parts = text.split(",")
    try:
        values = tuple(float(part) for part in parts)
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(value) for value in values):
        raise InputError(f"{name}: expected {count} comma-separated numbers, got {text!r}")
    return values


def _read_commands(path: str) -> tuple[tuple[float, float, float], ...]:
    file = Path(path)
    if not file.is_file():
        raise InputError(f"--commands: file not found: {path}")
    with file.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        columns = {name.strip().lower(): name for name in reader.fieldnames or []}
        missing = [name for name in ("t", "v", "w") if name not in columns]
        if missing:
            raise InputError(f"{path}: expected columns t, v, w; missing {', '.join(missing)}")
        rows = []
        for line, row in enumerate(reader, start=2):
            try:
                values = tuple(float(row[columns[name]]) for name in ("t", "v", "w"))
            except (TypeError, ValueError):
                raise InputError(
                    f"{path}: line {line}: expected numbers in t, v, w, got {row}"
                ) from None
            if not all(math.isfinite(value) for value in values):
                raise InputError(
                    f"{path}: line {line}: expected finite numbers, got {list(values)}"
                )
            rows.append(values)
    if not rows:
        raise InputError(f"{path}: expected at least one command row")
    return tuple(rows)


def _cmd_drive(args: argparse.Namespace) -> int:
    from husky_sim.resources import resolve_world
    from husky_sim.scenario import ScenarioConfig
    from husky_sim.sim.simulation import StartPose
    from husky_sim.sim.world_config import load_world

    world = load_world(resolve_world(args.world, "--world"))
    if args.commands:
        commands = _read_commands(args.commands)
        duration = args.duration or commands[-1][0] + 1.0
    else:
        if args.duration is None:
            raise InputError("--duration: required with --v (seconds to drive)")
        for name, value in (("--v", args.v), ("--w", args.w)):
            if not math.isfinite(value):
                raise InputError(f"{name}: expected a finite number, got {value}")
        commands = ((0.0, args.v, args.w),)
        duration = args.duration
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration: expected a positive number of seconds, got {duration}")
    x, y, yaw = _parse_floats(args.start, 3, "--start")
    scenario = ScenarioConfig(
        name=world.name,
        duration=duration,
        world=world,
        start=StartPose(x, y, math.radians(yaw)),
        commands=commands,
    )
    scenario = _seeded(scenario, args.seed)
    from husky_sim.api import run
    from husky_sim.navigation.open_loop import OpenLoopPolicy

    out_dir = _out_dir(args, scenario)
    return _report(run(scenario, out=out_dir, record=not args.no_record, policy=OpenLoopPolicy()))


def _cmd_scan(args: argparse.Namespace) -> int:
    from husky_sim.resources import resolve_world
    from husky_sim.sim.world_config import load_world

    world_config = load_world(resolve_world(args.world, "--world"))
    x, y, yaw = _parse_floats(args.pose, 3, "--pose")
    if not world_config.contains(x, y, margin=0.5):
        half_x, half_y = world_config.half_extent
        raise InputError(
            f"--pose: expected a point inside the world (|x| <= {half_x:g}, "
            f"|y| <= {half_y:g}), got [{x:g}, {y:g}]"
        )
    if args.seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {args.seed}")
    out = Path(args.out)
    if out.suffix != ".npz":
        raise InputError(f"--out: expected a .npz file name, got {args.out!r}")
    import mujoco
    import numpy as np

    from husky_sim.recording.outputs import atomic_write_npz
    from husky_sim.recording.scan_plot import plot_scan_birdseye
    from husky_sim.sensors.lidar import Lidar, LidarConfig
    from husky_sim.sensors.raycast import Raycaster
    from husky_sim.sensors.suite import sensor_rng
    from husky_sim.sim.simulation import Simulation, StartPose
    from husky_sim.sim.world import build_world

    mount = () if args.mount_height is None else (0.2, 0.0, args.mount_height)
    if args.mount_height is not None and not 0.2 <= args.mount_height <= 3.0:
        raise InputError(f"--mount-height: expected 0.2 to 3 m, got {args.mount_height:g}")
    config = LidarConfig(model=args.lidar, columns=args.columns, mount_position=mount)
    sim = Simulation(build_world(world_config), start=StartPose(x, y, math.radians(yaw)))
    raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    lidar = Lidar(config, sim.model, sim.semantics, sensor_rng(args.seed, "lidar"), raycaster)
    mujoco.mj_forward(sim.model, sim.data)  # the site where the mount put it
    cloud = lidar.sample(sim.data)
    atomic_write_npz(
        out,
        points=cloud.points,
        sensor_position=cloud.sensor_position,
        sensor_rotation=cloud.sensor_rotation,
        stamp=cloud.stamp,
        beams=cloud.beams,
        columns=cloud.columns,
    )
    preview = plot_scan_birdseye(
        cloud.points,
        out.with_suffix(".png"),
        title=f"{world_config.name} at ({x:g}, {y:g}, {yaw:g} deg): {cloud.points.size} points",
    )
    labels, counts = np.unique(cloud.points["label"], return_counts=True)
    from husky_sim.sim.semantics import CLASS_NAMES

    summary = ", ".join(f"{CLASS_NAMES[k]} {c}" for k, c in zip(labels, counts, strict=True))
    print(f"{cloud.points.size} points ({summary})")
    print(f"wrote {out} and {preview}")
    return EXIT_OK


def _cmd_view(args: argparse.Namespace) -> int:
    from husky_sim.resources import resolve_world
    from husky_sim.sim.world import build_world
    from husky_sim.sim.world_config import load_world

    world_config = load_world(resolve_world(args.world, "world"))
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise InputError(
            "DISPLAY: not set, and the interactive viewer needs a screen; headless, use "
            "`husky-sim run` and open its run.rrd in rerun"
        )
    world = build_world(world_config)
    import mujoco.viewer

    model, _ = world.compile()
    mujoco.viewer.launch(model)
    return EXIT_OK


def _cmd_experiment(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out else Path("runs") / "experiments" / args.name
    if args.name == "controllers":
        modes = _modes(args.modes, CONTROLLER_MODES)
        from husky_sim.experiments.controllers import run_controllers_experiment
        from husky_sim.experiments.physics import physics_runner

        metrics = run_controllers_experiment(out, modes=modes, physics_runner=physics_runner)
        passed = all(
            check.get("lyapunov_beats_pd_everywhere", True) for check in metrics["checks"].values()
        )
    elif args.name == "route":
        from husky_sim.experiments.route import run_route_experiment

        metrics = run_route_experiment(out, seed=args.seed)
        passed = all(row["success"] for row in metrics["rows"])
    elif args.name == "obstacles":
        from husky_sim.resources import resolve_scenario

        scenario = resolve_scenario(args.scenario, "--scenario") if args.scenario else None
        modes = _modes(args.modes, OBSTACLE_MODES)
        from husky_sim.experiments.obstacles import SCENARIO, run_obstacles_experiment

        scenario = scenario or SCENARIO
        metrics = run_obstacles_experiment(
            out, seeds=args.seeds or 1, modes=modes, scenario=scenario, jobs=args.jobs
        )
        # The bar: >= 95 % success in every mode, no collision in any run.
        passed = min(metrics["success_rate"].values()) >= 0.95 and not any(
            row["collisions"] for row in metrics["rows"]
        )
    elif args.name == "courses":
        from husky_sim.resources import resolve_scenario

        modes = _modes(args.modes, OBSTACLE_MODES)
        from husky_sim.experiments.courses import SCENARIO, run_courses_experiment

        scenario = resolve_scenario(args.scenario, "--scenario") if args.scenario else SCENARIO
        metrics = run_courses_experiment(
            out,
            courses=args.seeds or 50,
            first_seed=args.first_seed,
            difficulty=args.difficulty,
            modes=modes,
            scenario=scenario,
            jobs=args.jobs,
        )
        passed = metrics["passed"]
    elif args.name == "sensors":
        from husky_sim.experiments.sensors import run_sensors_experiment

        metrics = run_sensors_experiment(out, model_path=args.model, worlds=args.seeds or 20)
        passed = metrics["passed"]
    else:
        from husky_sim.experiments.campus import run_campus_experiment

        metrics = run_campus_experiment(out, seed=args.seed)
        passed = all(row["success"] for row in metrics["rows"])
    print((out / "table.md").read_text(), end="")
    print(f"outputs         {out}/ (table.md, table.csv, metrics.json, figures)")
    return EXIT_OK if passed else EXIT_FAILED


def _modes(text: str | None, known: tuple[str, ...]) -> tuple[str, ...]:
    """The --modes list (default: all `known`), each checked."""
    if text is None:
        return known
    modes = tuple(mode.strip() for mode in text.split(",") if mode.strip())
    unknown = [mode for mode in modes if mode not in known]
    if unknown or not modes:
        raise InputError(f"--modes: expected some of {', '.join(known)}, got {text!r}")
    return modes


def _cmd_worlds(args: argparse.Namespace) -> int:
    from husky_sim.catalog import catalog

    entries = catalog()
    width = max(len(entry.name) for entry in entries)
    for kind in ("world", "scenario"):
        print(f"{kind}s:")
        for entry in (entry for entry in entries if entry.kind == kind):
            print(f"  {entry.name:{width}s}  {entry.description}")
            print(f"  {'':{width}s}  {entry.path}")
    print("Name one with `husky-sim run NAME`, `--world NAME`, or give a YAML path.")
    return EXIT_OK


def _cmd_bench(args: argparse.Namespace) -> int:
    from husky_sim.bench import run_benchmarks

    figures = run_benchmarks(repeats=args.repeats)
    if args.json:
        print(json.dumps(figures, sort_keys=True))
    else:
        for key, value in figures.items():
            print(f"{key:28s} {value}")
    return EXIT_OK


_VERBS = {
    "run": _cmd_run,
    "sweep": _cmd_sweep,
    "drive": _cmd_drive,
    "scan": _cmd_scan,
    "view": _cmd_view,
    "worlds": _cmd_worlds,
    "bench": _cmd_bench,
    "plan": lambda args: _plan(args),
    "experiment": _cmd_experiment,
    "goto": lambda args: _goto(args),
    "course": lambda args: _course(args),
}


def _course(args: argparse.Namespace) -> int:
    from husky_sim.cli.course import cmd_course

    return cmd_course(args)


def _goto(args: argparse.Namespace) -> int:
    from husky_sim.cli.goto import cmd_goto

    return _report(cmd_goto(args))


def _plan(args: argparse.Namespace) -> int:
    from husky_sim.cli.plan import cmd_plan

    return cmd_plan(args)


if __name__ == "__main__":
    sys.exit(main())
