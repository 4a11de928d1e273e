"""How fast the command line answers: help, and input errors found before any simulation.

Usage: .venv/bin/python scripts/bench_cli.py [--repeats N] [--json]

Each figure is the median wall time (s) of N fresh `husky-sim` processes (the console script
beside this interpreter, else `python -m husky_sim.cli`), from start to exit, as a user sees it.
The bar (issue 13): every figure under 1 s.

  help_s             husky-sim --help
  run_help_s         husky-sim run --help
  missing_file_s     husky-sim run nonexistent.yaml (exit 2)
  unknown_key_s      husky-sim run SCENARIO with an unknown top-level key (exit 2)
  bad_seed_s         husky-sim run open_field --seed abc (exit 2, argparse)
  unknown_world_s    husky-sim drive --world no_such_world --v 1 --duration 1 (exit 2)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def husky_sim_command() -> list[str]:
    """The console script next to this interpreter, or the module when it is not installed."""
    script = Path(sys.executable).with_name("husky-sim")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "husky_sim.cli"]


def median_seconds(arguments: list[str], repeats: int, expected_code: int) -> float:
    """Median wall time (s) of `repeats` runs of husky-sim with `arguments`."""
    command = husky_sim_command() + arguments
    environment = {key: value for key, value in os.environ.items() if key != "DISPLAY"}
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        completed = subprocess.run(command, capture_output=True, text=True, env=environment)
        times.append(time.perf_counter() - start)
        if completed.returncode != expected_code:
            raise SystemExit(
                f"{' '.join(arguments)}: expected exit {expected_code}, "
                f"got {completed.returncode}: {completed.stderr.strip()[-300:]}"
            )
    return statistics.median(times)


def cli_figures(repeats: int = 5) -> dict[str, float]:
    """Median seconds of each probe (see the module docstring)."""
    with tempfile.TemporaryDirectory() as folder:
        unknown_key = Path(folder) / "unknown_key.yaml"
        unknown_key.write_text("name: typo\nduraton: 5\n", encoding="utf-8")
        probes = {
            "help_s": (["--help"], 0),
            "run_help_s": (["run", "--help"], 0),
            "missing_file_s": (["run", "nonexistent.yaml"], 2),
            "unknown_key_s": (["run", str(unknown_key)], 2),
            "bad_seed_s": (["run", "open_field", "--seed", "abc"], 2),
            "unknown_world_s": (
                ["drive", "--world", "no_such_world", "--v", "1", "--duration", "1"],
                2,
            ),
        }
        return {
            name: round(median_seconds(arguments, repeats, code), 3)
            for name, (arguments, code) in probes.items()
        }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="processes per figure (median)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    figures = cli_figures(max(1, args.repeats))
    if args.json:
        print(json.dumps(figures, sort_keys=True))
    else:
        for name, seconds in figures.items():
            print(f"{name:20s} {seconds:.3f}")
    return 0 if all(seconds < 1.0 for seconds in figures.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
