"""`husky-sim experiment sensors`: the traversability CNN against the geometric baseline, per
LiDAR model and mount, on held-out worlds with vegetation.

Each held-out set (`HELD_OUT`) is one sensor at one mount height: `worlds` random worlds with
vegetation (bushes, hedges, tall grass hiding rocks, curbs, ditches; dataset.random_world) and
`scans` sweeps per world, at the model's datasheet noise, no dropout. Its dataset seed
(`SEED_BASE` + index) is far from any training seed, so no world of a set was trained on. The
sets are generated once into `out/data/<name>/` and reused while their manifest's config
matches (a re-run only scores).

The CNN and two geometric baselines score every point (traversable is the positive class):
the hand-set one the navigator uses and the one tuned on training worlds
(geometric.TUNED_GEOMETRIC). The bar (issue 18), for every set but the training default: CNN
F1 >= 0.97 and at least 0.02 above the better baseline's. Writes table.md, table.csv and
metrics.json; the exit code is 0 only when every set meets the bar.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

from husky_sim.perception.dataset import (
    DatasetConfig,
    config_record,
    generate_dataset,
    iter_scans,
)

# Seeds 90_000+ and 91_000+ were development sets (the errors per class were read on them while the
# input features were chosen); these were first scored with the shipped model.
SEED_BASE = 92_000
MIN_F1 = 0.97
MIN_MARGIN = 0.02


@dataclass(frozen=True)
class HeldOutSet:
    """One evaluation set: a LiDAR model at a fixed mount height (m above the ground)."""

    model: str
    mount_height: float
    default: bool = False  # the training default (reported, not held to the bar)

    @property
    def name(self) -> str:
        return f"{self.model}@{self.mount_height:.2f}m"


HELD_OUT: tuple[HeldOutSet, ...] = (
    HeldOutSet("OS1-128", 0.70, default=True),  # the Husky's own mount
    HeldOutSet("HDL-64E", 1.73),  # a car roof (KITTI)
    HeldOutSet("OS1-64", 1.10),
    HeldOutSet("VLP-16", 0.50),  # a small robot's top plate
    HeldOutSet("HDL-32E", 1.50),
    HeldOutSet("OS0-128", 0.90),
)


def held_out_config(index: int, held_out: HeldOutSet, worlds: int, scans: int) -> DatasetConfig:
    """The dataset of one held-out set."""
    height = (held_out.mount_height, held_out.mount_height)
    return DatasetConfig(
        worlds=worlds,
        scans_per_world=scans,
        seed=SEED_BASE + index,
        sensors=(held_out.model,),
        mount_height=height,
        vegetation=True,
    )


def _dataset(folder: Path, config: DatasetConfig) -> Path:
    """The folder of a held-out set, generated unless it already holds this config."""
    manifest = folder / "manifest.json"
    if manifest.is_file():
        try:
            stored = json.loads(manifest.read_text(encoding="utf-8")).get("config")
        except (OSError, ValueError, AttributeError):
            stored = None
        if stored == config_record(config):
            return folder
    generate_dataset(config, folder, progress=False)
    return folder


def run_sensors_experiment(
    out: Path,
    model_path: str | None = None,
    worlds: int = 20,
    scans: int = 3,
    sets: tuple[HeldOutSet, ...] = HELD_OUT,
    log=print,
) -> dict:
    """Generate (or reuse) every held-out set, score both classifiers, write the tables."""
    from husky_sim.perception.training import evaluate_scans
    from husky_sim.perception.traversability import TraversabilityClassifier
    from husky_sim.recording.outputs import atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    classifier = TraversabilityClassifier(model_path, "cnn")
    rows = []
    for index, held_out in enumerate(sets):
        config = held_out_config(index, held_out, worlds, scans)
        folder = _dataset(out / "data" / held_out.name, config)
        result = evaluate_scans(list(iter_scans(folder)), classifier.network, classifier.threshold)
        cnn, geometric, tuned = result["cnn"], result["geometric"], result["geometric_tuned"]
        margin = cnn["f1"] - max(geometric["f1"], tuned["f1"])  # over the better baseline
        meets = cnn["f1"] >= MIN_F1 and margin >= MIN_MARGIN
        rows.append(
            {
                "set": held_out.name,
                "model": held_out.model,
                "mount_height_m": held_out.mount_height,
                "training_default": held_out.default,
                "scans": result["scans"],
                "points": result["points"],
                "points_per_scan": result["points"] / max(result["scans"], 1),
                "cnn": cnn,
                "geometric": geometric,
                "geometric_tuned": tuned,
                "f1_margin": margin,
                "cnn_ms_median": result["cnn_ms_median"],
                "geometric_ms_median": result["geometric_ms_median"],
                "geometric_tuned_ms_median": result["geometric_tuned_ms_median"],
                "meets_bar": meets or held_out.default,
            }
        )
        log(
            f"{held_out.name}: CNN F1 {cnn['f1']:.4f}, geometric {geometric['f1']:.4f}, "
            f"tuned geometric {tuned['f1']:.4f}"
        )
    metrics = {
        "threshold": classifier.threshold,
        "model": str(model_path or "shipped"),
        "bar": {"min_f1": MIN_F1, "min_margin": MIN_MARGIN},
        "rows": rows,
        "passed": all(row["meets_bar"] for row in rows),
    }
    atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    atomic_write_text(out / "table.md", table_markdown(rows))
    atomic_write_text(out / "table.csv", table_csv(rows))
    return metrics


_COLUMNS = ("precision", "recall", "f1")
_SCORERS = ("cnn", "geometric", "geometric_tuned")


def table_markdown(rows: list[dict]) -> str:
    """One row per set: precision / recall / F1 of the CNN, the hand-set geometric baseline
    and the tuned one, the CNN's F1 margin over the better baseline, classify ms."""
    lines = [
        "| sensor @ mount | points/scan | CNN P / R / F1 | geometric P / R / F1 "
        "| tuned geometric P / R / F1 | F1 margin | CNN ms | geo ms | bar |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        scores = [
            " / ".join(f"{row[name][key]:.3f}" for key in _COLUMNS[:2])
            + f" / **{row[name]['f1']:.4f}**"
            for name in _SCORERS
        ]
        bar = "default" if row["training_default"] else ("met" if row["meets_bar"] else "MISSED")
        lines.append(
            f"| {row['set']} | {row['points_per_scan']:.0f} | {' | '.join(scores)} | "
            f"{row['f1_margin']:+.4f} | {row['cnn_ms_median']:.0f} | "
            f"{row['geometric_ms_median']:.0f} | {bar} |"
        )
    return "\n".join(lines) + "\n"


def table_csv(rows: list[dict]) -> str:
    """The table as CSV, one line per set."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    header = ["set", "model", "mount_height_m", "scans", "points"]
    header += [f"{name}_{key}" for name in _SCORERS for key in _COLUMNS]
    header += ["f1_margin", "cnn_ms_median", "geometric_ms_median", "meets_bar"]
    writer.writerow(header)
    for row in rows:
        writer.writerow(
            [row["set"], row["model"], row["mount_height_m"], row["scans"], row["points"]]
            + [f"{row[name][key]:.6f}" for name in _SCORERS for key in _COLUMNS]
            + [
                f"{row['f1_margin']:.6f}",
                f"{row['cnn_ms_median']:.2f}",
                f"{row['geometric_ms_median']:.2f}",
                row["meets_bar"],
            ]
        )
    return buffer.getvalue()
