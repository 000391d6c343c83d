"""How often a dataset's actions sit at their bounds: the check behind issue 13's "bang-bang" warning.

An action dimension is *at its bound* in a frame when its value is within ``tol`` x (high - low) of ``low``
or of ``high``. A demonstrator that keeps a dimension there (a saturated PPO mean, clipped by the env) is
hard to imitate and unlike what a glove produces, and a range the expert keeps hitting may be too small.
``telecatch collect`` records the report in ``meta/telecatch_collection.json`` (``action_saturation``) and
on the dataset card; ``telecatch check-actions --root=<dataset>`` prints it for any LeRobot dataset folder.
"""
from __future__ import annotations

import glob
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

DEFAULT_LIMIT = 0.20   # a dimension may sit at a bound in at most this fraction of frames
DEFAULT_TOL = 1e-3     # "at the bound": within this fraction of the range from it


def bound_fractions(actions, low: float = -1.0, high: float = 1.0, tol: float = DEFAULT_TOL) -> np.ndarray:
    """(A,) fraction of the frames of ``actions`` (N, A) at ``low`` or ``high`` (within tol x range)."""
    a = np.asarray(actions, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] == 0:
        raise ValueError(f"actions has shape {a.shape}; expected (frames, action_dims) with at least one frame")
    if not high > low:
        raise ValueError(f"bounds low={low}, high={high}; expected low < high")
    margin = tol * (high - low)
    at_bound = (a <= low + margin) | (a >= high - margin)   # (N, A)
    return at_bound.mean(axis=0)


def check_settings(limit: float, tol: float) -> None:
    """ValueError naming the field when ``limit`` is not a fraction or ``tol`` not a fraction below one half."""
    if not 0.0 <= limit <= 1.0:
        raise ValueError(f"limit={limit}; expected a fraction of frames in [0, 1]")
    if not 0.0 <= tol < 0.5:
        raise ValueError(f"tol={tol}; expected a fraction of the action range in [0, 0.5)")


def saturation_report(actions, names: Sequence[str] | None = None, limit: float = DEFAULT_LIMIT,
                      tol: float = DEFAULT_TOL, low: float = -1.0, high: float = 1.0) -> dict:
    """Per-dimension bound fractions, the dimensions over ``limit`` (worst first) and the verdict."""
    check_settings(limit, tol)
    frac = bound_fractions(actions, low, high, tol)
    names = list(names) if names is not None else [f"action[{i}]" for i in range(len(frac))]
    if len(names) != len(frac):
        raise ValueError(f"{len(names)} action names for {len(frac)} action dimensions")
    order = np.argsort(-frac, kind="stable")
    over = [names[i] for i in order if frac[i] > limit]
    return {"limit": limit, "tolerance": tol, "bounds": [low, high], "frames": int(np.asarray(actions).shape[0]),
            "fraction_at_bound": {n: round(float(f), 4) for n, f in zip(names, frac)},
            "over_limit": over, "passed": not over}


def saturation_warning(report: dict) -> str | None:
    """One line for a failing report (None when it passed)."""
    if report["passed"]:
        return None
    frac = report["fraction_at_bound"]
    worst = ", ".join(f"{n} {100 * frac[n]:.0f}%" for n in report["over_limit"][:5])
    return (f"warning: {len(report['over_limit'])} of {len(frac)} action dimensions sit at their bounds in more "
            f"than {100 * report['limit']:.0f}% of the {report['frames']} frames ({worst}"
            f"{', ...' if len(report['over_limit']) > 5 else ''})")


def dataset_actions(root: str | Path, key: str = "action") -> np.ndarray:
    """(N, A) every frame's ``key`` from a LeRobot v3 dataset folder's ``data/*/*.parquet`` files."""
    from .parquet_read import read_table

    files = sorted(glob.glob(str(Path(root) / "data" / "*" / "*.parquet")))
    if not files:
        raise FileNotFoundError(f"no data/*/*.parquet under {root}: expected a LeRobot v3 dataset folder")
    parts = [np.asarray(read_table(f, columns=[key]).column(key).to_pylist(), dtype=np.float64) for f in files]
    return np.concatenate(parts, axis=0)


def action_names(root: str | Path, key: str = "action") -> list[str] | None:
    """The names of ``key``'s dimensions in the dataset's ``meta/info.json`` (a list, or a dict of lists
    flattened in order), None when it has none."""
    import json

    names = json.loads((Path(root) / "meta" / "info.json").read_text())["features"][key].get("names")
    if isinstance(names, dict):
        names = [n for group in names.values() for n in group]
    return [str(n) for n in names] if names else None


def dataset_saturation(root: str | Path, limit: float = DEFAULT_LIMIT, tol: float = DEFAULT_TOL) -> dict:
    """``saturation_report`` of a LeRobot v3 dataset folder's actions (bounds [-1, 1], the env's)."""
    return saturation_report(dataset_actions(root), action_names(root), limit, tol)


@dataclass
class CheckActionsConfig:
    root: str = ""                 # a LeRobot v3 dataset folder (e.g. one written by `telecatch collect`)
    limit: float = DEFAULT_LIMIT   # the most a dimension may sit at a bound (fraction of frames)
    tol: float = DEFAULT_TOL       # "at the bound": within tol x (high - low) of it


def run(cfg: CheckActionsConfig) -> int:
    """Print the report; exit status 1 when a dimension is over the limit (a check, like a linter)."""
    try:
        check_settings(cfg.limit, cfg.tol)
    except ValueError as err:
        raise SystemExit(f"telecatch check-actions: --{err}") from None
    root = Path(cfg.root)
    if not cfg.root or not (root / "meta" / "info.json").is_file():
        raise SystemExit(f"telecatch check-actions: --root={cfg.root!r} is not a LeRobot dataset folder; expected "
                         "--root=<folder with meta/info.json and data/*/*.parquet>")
    try:
        report = dataset_saturation(root, cfg.limit, cfg.tol)
    except (FileNotFoundError, KeyError, ValueError) as err:
        raise SystemExit(f"telecatch check-actions: --root={cfg.root!r}: {err}") from None
    print("| action | frames at a bound |\n|---|---|")
    for name, f in sorted(report["fraction_at_bound"].items(), key=lambda kv: -kv[1]):
        print(f"| {name} | {100 * f:.1f}% |")
    print(saturation_warning(report) or f"ok: no action dimension at its bounds in more than "
                                           f"{100 * cfg.limit:.0f}% of the {report['frames']} frames")
    return 0 if report["passed"] else 1


__all__ = ["bound_fractions", "check_settings", "saturation_report", "saturation_warning", "dataset_actions",
           "action_names", "dataset_saturation", "CheckActionsConfig", "run", "DEFAULT_LIMIT", "DEFAULT_TOL"]
