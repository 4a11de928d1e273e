"""Generate worlds/routes/campus_loop.csv: a recorded-looking 173 m closed loop (thesis ch. 7).

The thesis' field route was driven by hand and logged from /gnss/fix into a rosbag, then exported
with `rostopic echo -p`. This script makes a stand-in with the same character, from a fixed
seed: a smooth closed loop of exactly 173 m on open ground near the RTK base station (the local
frame reference), driven at a speed that wanders between ~0.3 and ~1.1 m/s with a standstill
at the start, a pause halfway and a standstill at the end, so the 10 Hz fixes are irregularly
spaced; each fix carries ~1 cm of RTK noise and the driver's few centimetres of weave.

    .venv/bin/python scripts/make_route.py [--out worlds/routes/campus_loop.csv] [--seed 173]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from husky_sim.geo import LocalFrame

LOOP_LENGTH = 173.0  # m, thesis 7.3
FIX_RATE = 10.0  # Hz
RTK_NOISE = 0.01  # m, one sigma per horizontal axis (Harxon TS100 RTK)
START_EPOCH_NS = 1_717_761_600_000_000_000  # 2024-06-07 12:00 UTC
COLUMNS = (
    "%time",
    "field.header.seq",
    "field.header.stamp",
    "field.header.frame_id",
    "field.status.status",
    "field.status.service",
    "field.latitude",
    "field.longitude",
    "field.altitude",
)


def loop_shape(samples: int = 4000) -> np.ndarray:
    """A smooth, slightly irregular closed loop (local m), scaled to LOOP_LENGTH, start first.

    The loop lies north of the base station: it starts 5 m from it (4 m east, 3 m north),
    heading east, and runs counter-clockwise around a centre ~26 m further north, never
    closer than ~3.7 m to the station.
    """
    angle = np.linspace(-0.5 * math.pi, 1.5 * math.pi, samples, endpoint=False)
    radius = 1.0 + 0.18 * np.cos(2.0 * angle + 0.4) + 0.05 * np.sin(3.0 * angle)
    curve = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    closed = np.vstack([curve, curve[:1]])
    perimeter = np.linalg.norm(np.diff(closed, axis=0), axis=1).sum()
    curve *= LOOP_LENGTH / perimeter
    return curve - curve[0] + np.array([4.0, 3.0])


def arc_length_positions(curve: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """Points at the given arc lengths (m) along the closed curve."""
    closed = np.vstack([curve, curve[:1]])
    cumulative = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    wrapped = np.clip(distances, 0.0, cumulative[-1])
    return np.column_stack(
        [np.interp(wrapped, cumulative, closed[:, 0]), np.interp(wrapped, cumulative, closed[:, 1])]
    )


def speed_profile(rng: np.random.Generator, ticks: int) -> np.ndarray:
    """A hand-driven speed (m/s) per fix: slow random wander, clipped to a joystick's range."""
    slow = np.zeros(ticks)
    for period in (35.0, 17.0, 7.0):
        phase = rng.uniform(0.0, 2.0 * math.pi)
        amplitude = rng.uniform(0.08, 0.2)
        slow += amplitude * np.sin(2.0 * math.pi * np.arange(ticks) / (period * FIX_RATE) + phase)
    return np.clip(0.7 + slow + 0.03 * rng.standard_normal(ticks), 0.3, 1.1)


def drive(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Fix times (s) and arc lengths (m): still 3 s, drive, pause 4 s halfway, drive, still 2 s."""
    speeds = speed_profile(rng, 20_000)
    distances: list[float] = [0.0] * int(3 * FIX_RATE)
    travelled, tick, paused = 0.0, 0, False
    while travelled < LOOP_LENGTH:
        if not paused and travelled > 0.5 * LOOP_LENGTH:
            distances += [travelled] * int(4 * FIX_RATE)
            paused = True
        # Ramp up from standstill over ~2 s, as a driver easing the joystick forward.
        ramp = min(1.0, (tick + 1) / (2.0 * FIX_RATE))
        travelled = min(LOOP_LENGTH, travelled + ramp * speeds[tick] / FIX_RATE)
        distances.append(travelled)
        tick += 1
    distances += [LOOP_LENGTH] * int(2 * FIX_RATE)
    times = np.arange(len(distances)) / FIX_RATE + rng.uniform(-0.003, 0.003, len(distances))
    return times, np.asarray(distances)


def recorded_positions(rng: np.random.Generator, curve: np.ndarray, distances: np.ndarray):
    """Logged local positions (m): curve point + smooth driver weave + RTK noise."""
    ideal = arc_length_positions(curve, distances)
    ahead = arc_length_positions(curve, distances + 0.05) - ideal
    ahead_norm = np.maximum(np.linalg.norm(ahead, axis=1, keepdims=True), 1e-9)
    normal = np.column_stack([-ahead[:, 1], ahead[:, 0]]) / ahead_norm
    phase = rng.uniform(0.0, 2.0 * math.pi, 2)
    weave = 0.03 * np.sin(distances / 6.0 + phase[0]) + 0.02 * np.sin(distances / 2.3 + phase[1])
    noise = RTK_NOISE * rng.standard_normal((len(distances), 2))
    return ideal + weave[:, None] * normal + noise


def write_csv(path: Path, times: np.ndarray, points: np.ndarray, rng: np.random.Generator) -> None:
    frame = LocalFrame()
    latitudes, longitudes = frame.to_latlon(points[:, 0], points[:, 1])
    altitudes = 95.2 + 0.004 * points[:, 1] + 0.015 * rng.standard_normal(len(points))
    stamps = START_EPOCH_NS + np.round(times * 1e9).astype(np.int64)
    received = stamps + rng.integers(15_000_000, 45_000_000, len(points))
    lines = [",".join(COLUMNS)]
    for seq, (stamp, arrival, lat, lon, alt) in enumerate(
        zip(stamps, received, latitudes, longitudes, altitudes, strict=True)
    ):
        lines.append(f"{arrival},{seq},{stamp},gps,2,15,{lat:.9f},{lon:.9f},{alt:.3f}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("worlds/routes/campus_loop.csv"))
    parser.add_argument("--seed", type=int, default=173)
    arguments = parser.parse_args()
    rng = np.random.default_rng(arguments.seed)
    curve = loop_shape()
    times, distances = drive(rng)
    points = recorded_positions(rng, curve, distances)
    write_csv(arguments.out, times, points, rng)
    spans = points.max(axis=0) - points.min(axis=0)
    print(
        f"{arguments.out}: {len(points)} fixes over {times[-1]:.1f} s, loop {LOOP_LENGTH} m, "
        f"extent {spans[0]:.1f} x {spans[1]:.1f} m"
    )


if __name__ == "__main__":
    main()
