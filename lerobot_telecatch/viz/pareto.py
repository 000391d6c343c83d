"""The Pareto picture of shared autonomy: success against how far the robot strays from the operator.

One point per method of an ``eval-teleop`` result: x = ``ref_distance_hold`` (left = the robot follows the
operator once the object is held), and, with an intent, a second panel with x = ``intent_error``
(left = it ends where the operator wanted); y = success with its Wilson 95% interval (up = it catches).
The corner up and left is where shared autonomy should sit.
"""
from __future__ import annotations

import math
from pathlib import Path


def pareto_points(results: dict, metric: str) -> list[tuple[str, float, float, float, float]]:
    """(label, x, success, ci_low, ci_high) of every method with a finite ``metric`` mean (success in %)."""
    points = []
    for label, m in results["methods"].items():
        cell = m.get("agency", {}).get(metric)
        if not cell or not cell["n"] or not math.isfinite(cell["mean"]):
            continue
        mean = m["mean"]
        points.append((label, cell["mean"], 100 * mean["rate"], 100 * mean["ci95_low"], 100 * mean["ci95_high"]))
    return points


PANELS = (("ref_distance_hold", "ref_distance_hold (normalised action units)", 1.0),
          ("intent_error", "intent_error on successful episodes (mm)", 1000.0))


def method_colors(runs: dict[str, dict]) -> dict[str, str]:
    """One colour per method label across every run (first appearance order), so a method looks the same in
    every panel."""
    labels = dict.fromkeys(label for r in runs.values() for label in r["methods"])
    return {label: f"C{i % 10}" for i, label in enumerate(labels)}


def _panel(ax, results: dict, metric: str, xlabel: str, scale: float, colors: dict[str, str]) -> None:
    for label, x, y, lo, hi in pareto_points(results, metric):
        color = colors[label]
        ax.errorbar([scale * x], [y], yerr=[[y - lo], [hi - y]], fmt="o", color=color, capsize=3)
        ax.annotate(label, (scale * x, y), textcoords="offset points", xytext=(5, 4), fontsize=7, color=color)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success (%) with 95% CI")
    ax.set_ylim(0, 100)
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)


def pareto_grid(runs: dict[str, dict], path: Path) -> None:
    """One row per run (e.g. per operator profile: ``{"novice": results, ...}``), one column per metric
    that any run has (``ref_distance_hold``, ``intent_error``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    has = lambda metric: any(metric in m.get("agency", {}) for r in runs.values() for m in r["methods"].values())
    panels = [p for p in PANELS if has(p[0])]
    fig, axes = plt.subplots(len(runs), len(panels), figsize=(6 * len(panels), 4.5 * len(runs)), squeeze=False)
    colors = method_colors(runs)
    for row, (title, results) in zip(axes, runs.items()):
        for ax, (metric, xlabel, scale) in zip(row, panels):
            _panel(ax, results, metric, xlabel, scale, colors)
            ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pareto_plot(results: dict, path: Path, title: str = "") -> None:
    """The picture of one ``eval-teleop`` result (``pareto.png``)."""
    pareto_grid({title: results}, path)


__all__ = ["method_colors", "pareto_grid", "pareto_plot", "pareto_points"]
