"""PPO training curves: the tensorboard scalars of a ``train-rl`` run as one CSV (shipped beside the
expert, so a report can plot the paper's reward-term curves without the run folder).

Rows: one per PPO iteration; columns: ``iteration`` then one per tag (``reward/dist``, ...).
A resumed run writes several event files; a later file's value for an iteration replaces an earlier one.
"""
from __future__ import annotations

import csv
from pathlib import Path

CURVE_TAGS = ("Train/mean_reward", "episode/success_rate", "episode/drop_rate", "reward/dist", "reward/rot",
              "reward/ftip_dist", "reward/lin", "reward/ang", "reward/act", "reward/torque", "reward/power",
              "reward/drop")
CURVES_FILE = "training_curves.csv"


def read_scalars(log_dir: str | Path, tags: tuple[str, ...] = CURVE_TAGS) -> dict[int, dict[str, float]]:
    """{iteration: {tag: value}} from every event file directly in ``log_dir`` (oldest first)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    rows: dict[int, dict[str, float]] = {}
    for path in sorted(Path(log_dir).glob("events.out.tfevents.*"), key=lambda p: p.stat().st_mtime):
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in set(tags) & set(acc.Tags().get("scalars", [])):
            for event in acc.Scalars(tag):
                rows.setdefault(int(event.step), {})[tag] = float(event.value)
    return rows


def write_curves_csv(rows: dict[int, dict[str, float]], path: str | Path,
                     tags: tuple[str, ...] = CURVE_TAGS) -> Path:
    path = Path(path)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["iteration", *tags])
        for it in sorted(rows):
            writer.writerow([it, *(rows[it].get(t, "") for t in tags)])
    return path


def read_curves_csv(path: str | Path) -> dict[str, list[tuple[int, float]]]:
    """{tag: [(iteration, value), ...]} with empty cells skipped."""
    curves: dict[str, list[tuple[int, float]]] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            it = int(row.pop("iteration"))
            for tag, value in row.items():
                if value not in ("", None):
                    curves.setdefault(tag, []).append((it, float(value)))
    return curves


def export_curves(log_dir: str | Path, expert_dir: str | Path) -> Path:
    """``log_dir``'s event files -> ``<expert_dir>/training_curves.csv``."""
    return write_curves_csv(read_scalars(log_dir), Path(expert_dir) / CURVES_FILE)
