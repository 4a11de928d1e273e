"""`husky-sim goto`: plan over the OSM roads from the first GNSS fix and drive there."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from husky_sim.cli.plan import parse_target, resolve_goal, xy_text
from husky_sim.errors import InputError


def cmd_goto(args: argparse.Namespace):
    """Parse the goal options and run; returns the RunResult for the CLI's summary. The
    parser is husky_sim.cli's (`goto`): --world is a world YAML or a built-in world's name."""
    if args.seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {args.seed}")
    if not (math.isfinite(args.max_snap) and args.max_snap > 0):
        raise InputError(f"--max-snap: expected a positive number of metres, got {args.max_snap}")
    from husky_sim.navigation.goto import load_campus, run_goto
    from husky_sim.resources import resolve_world

    campus = load_campus(resolve_world(args.world, "--world"))
    goal, goal_text = resolve_goal(args, campus.osm.frame)
    origin = parse_target(args.origin, "--from")
    out_dir = Path(args.out) if args.out else Path("runs") / f"goto-{args.seed}"
    origin_text = args.origin if isinstance(origin, str) else xy_text(origin)
    print(f"goto            {origin_text} -> {goal_text}")
    result = run_goto(campus, origin, goal, out_dir, args.seed, not args.no_record, args.max_snap)
    return result
