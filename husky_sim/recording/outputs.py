"""Run outputs: trajectory.csv (one row per control tick) and metrics.json, written atomically.

Files are written to a temporary name and renamed into place, so an interrupted or failed run
never leaves a half-written file over an earlier good one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

TRAJECTORY_COLUMNS = (
    "t",
    "x",
    "y",
    "yaw",
    "lat",
    "lon",
    "v_cmd",
    "w_cmd",
    "xte",
    "target_index",
    "est_x",
    "est_y",
    "est_yaw",
    "v",
    "w",
)
_DECIMALS = {"lat": 9, "lon": 9}


def atomic_write_text(path: Path, text: str) -> None:
    """Write `text` to `path` through a temporary file in the same folder."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_npz(path: Path, **arrays: Any) -> None:
    """Write `arrays` as a compressed .npz to `path` through a temporary file."""
    import numpy as np

    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


def atomic_write_bytes(path: Path, payload: bytes) -> None:
    """Write `payload` to `path` through a temporary file in the same folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(payload)
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _format(column: str, value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, int):
        return str(value)
    value = float(value)
    if not math.isfinite(value):
        return ""
    decimals = _DECIMALS.get(column, 6)
    return f"{round(value, decimals) + 0.0:.{decimals}f}"  # + 0.0 turns -0.0 into 0.0


@dataclass
class TrajectoryLog:
    """Rows of the trajectory, one per control tick, in TRAJECTORY_COLUMNS order."""

    rows: list[tuple] = field(default_factory=list)

    def append(self, **values: Any) -> None:
        """Add one row; missing columns are left empty (not applicable to this run)."""
        unknown = set(values) - set(TRAJECTORY_COLUMNS)
        if unknown:
            raise KeyError(f"unknown trajectory columns: {sorted(unknown)}")
        self.rows.append(tuple(values.get(column) for column in TRAJECTORY_COLUMNS))

    def to_csv(self) -> str:
        """The CSV text: a header and fixed-precision rows (byte-identical for identical runs)."""
        lines = [",".join(TRAJECTORY_COLUMNS)]
        for row in self.rows:
            lines.append(
                ",".join(_format(c, v) for c, v in zip(TRAJECTORY_COLUMNS, row, strict=True))
            )
        return "\n".join(lines) + "\n"

    def write(self, path: Path) -> None:
        atomic_write_text(path, self.to_csv())


def write_rows_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """A table of dict rows (same keys, in order) as CSV, written atomically."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buffer.getvalue())


def write_metrics(path: Path, metrics: dict[str, Any]) -> None:
    """metrics.json with sorted keys; floats rounded to 6 decimals, NaN written as null."""

    def clean(value: Any) -> Any:
        if isinstance(value, float):
            return round(value, 6) if math.isfinite(value) else None
        if isinstance(value, dict):
            return {key: clean(item) for key, item in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(item) for item in value]
        return value

    atomic_write_text(path, json.dumps(clean(metrics), indent=2, sort_keys=True) + "\n")
