"""`husky-sim plan`: argument parsing, outputs and input errors."""

from __future__ import annotations

import argparse
import csv
import re
from pathlib import Path

import numpy as np
import pytest

from husky_sim.cli.plan import add_plan_parser, cmd_plan
from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame

CAMPUS = Path(__file__).resolve().parents[1] / "worlds" / "campus" / "campus.osm"


def _parse(*arguments: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="husky-sim")
    add_plan_parser(parser.add_subparsers(dest="verb", required=True))
    return parser.parse_args(["plan", "--osm", str(CAMPUS), *arguments])


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    return rows[0], np.array(rows[1:], dtype=float)


def test_innova_to_altet_writes_csv_and_png(tmp_path: Path, capsys) -> None:
    out = tmp_path / "plan"
    assert cmd_plan(_parse("--from", "Innova", "--to", "Altet", "--out", str(out))) == 0
    printed = capsys.readouterr().out
    length = float(re.search(r"length\s+([0-9.]+) m", printed).group(1))
    assert length == pytest.approx(247.6, abs=0.1)
    nodes = int(re.search(r"nodes\s+([0-9]+)", printed).group(1))
    header, latlon = _read_csv(out / "global_path.csv")
    assert header == ["latitude", "longitude"]
    assert len(latlon) == nodes
    x, y = LocalFrame().to_local(latlon[:, 0], latlon[:, 1])
    steps = np.hypot(np.diff(x), np.diff(y))
    assert steps.sum() == pytest.approx(length, abs=0.1)
    assert (x[0], y[0]) == pytest.approx((-100.0, 0.0), abs=0.02)  # below Innova's entrance
    png = (out / "route.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000


def test_goal_by_latitude_longitude_matches_goal_by_xy(tmp_path: Path, capsys) -> None:
    frame = LocalFrame()
    latitude, longitude = frame.to_latlon(100.0, -20.0)
    cmd_plan(
        _parse(
            "--to-lat",
            f"{latitude:.9f}",
            "--to-lon",
            f"{longitude:.9f}",
            "--out",
            str(tmp_path / "a"),
        )
    )
    cmd_plan(_parse("--to-xy", "100,-20", "--from", "0,0", "--out", str(tmp_path / "b")))
    _, by_latlon = _read_csv(tmp_path / "a" / "global_path.csv")
    _, by_xy = _read_csv(tmp_path / "b" / "global_path.csv")
    np.testing.assert_allclose(by_latlon, by_xy, atol=1e-8)
    lengths = re.findall(r"length\s+([0-9.]+) m", capsys.readouterr().out)
    assert lengths[0] == lengths[1]


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (("--to", "Nowhere"), r"^goal: unknown building 'Nowhere' \(known: Altamira, "),
        (("--to", "Altet", "--from", "Atlantis"), r"^origin: unknown building 'Atlantis'"),
        (("--to-xy", "12;5"), r"^--to-xy: expected X,Y in metres .* got '12;5'$"),
        (("--to-xy", "1,2,3"), r"^--to-xy: expected X,Y"),
        (("--to-xy", "nan,2"), r"^--to-xy: expected X,Y"),
        (("--to", "Altet", "--from", "5,abc"), r"^--from: expected X,Y"),
        (("--to-lat", "38.27"), r"^--to-lon: required with --to-lat$"),
        (("--to", "Altet", "--to-lon", "-0.68"), r"^--to-lon: only with --to-lat$"),
        (("--to-lat", "95", "--to-lon", "0"), r"^--to-lat: expected degrees in \[-90, 90\]"),
        (("--to-xy", "0,500"), r"^goal \(0.0, 500.0\) m: nearest road is"),
        (("--to", "Altet", "--max-snap", "-1"), r"^--max-snap: expected a positive number"),
    ],
)
def test_bad_input_is_an_input_error(tmp_path: Path, arguments, message: str) -> None:
    with pytest.raises(InputError, match=message):
        cmd_plan(_parse(*arguments, "--out", str(tmp_path)))
    assert not (tmp_path / "global_path.csv").exists()


def test_missing_osm_file_is_an_input_error(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    add_plan_parser(parser.add_subparsers(dest="verb"))
    args = parser.parse_args(["plan", "--osm", str(tmp_path / "none.osm"), "--to", "Altet"])
    with pytest.raises(InputError, match="OSM file not found"):
        cmd_plan(args)


def test_goal_options_are_exclusive_and_required() -> None:
    with pytest.raises(SystemExit):
        _parse("--to", "Altet", "--to-xy", "1,2")
    with pytest.raises(SystemExit):
        _parse("--out", "x")
