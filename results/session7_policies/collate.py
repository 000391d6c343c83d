"""Collate this session's eval-teleop runs into the step-curve table / plot and the 1300 vs 256-point
comparison on the same seeds.

    python results/session7_policies/collate.py --evals /work/s7/eval --out results/session7_policies

Reads ``<evals>/<run>_<step>/episodes.jsonl`` (one row per episode: method, object, seed, success) and
``<evals>/s6_k1300_2000/episodes.jsonl``; rates with Wilson 95% intervals (lerobot_telecatch.stats)."""
from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from lerobot_telecatch.stats import wilson_interval

POLICY = "policy:DP-U3R"


def episodes(folder: Path, method: str = POLICY, max_trial: int | None = None) -> list[dict]:
    rows = [json.loads(line) for line in (folder / "episodes.jsonl").read_text().splitlines() if line.strip()]
    rows = [r for r in rows if r["method"] == method]
    return [r for r in rows if max_trial is None or r["seed"] % 1000 < max_trial]


def rate(rows: list[dict]) -> dict:
    s, n = sum(bool(r["success"]) for r in rows), len(rows)
    lo, hi = wilson_interval(s, n)
    return {"successes": s, "trials": n, "rate": s / n, "ci95_low": lo, "ci95_high": hi}


def fmt(r: dict) -> str:
    return f"{100 * r['rate']:.1f} [{100 * r['ci95_low']:.1f}, {100 * r['ci95_high']:.1f}] ({r['successes']}/{r['trials']})"


def step_curve(evals: Path, run: str) -> dict[int, dict]:
    out = {}
    for folder in sorted(evals.glob(f"{run}_[0-9]*")):
        m = re.fullmatch(rf"{run}_(\d+)", folder.name)
        if m and (folder / "episodes.jsonl").exists():
            out[int(m.group(1))] = rate(episodes(folder))
    return out


def plot(curves: dict[str, dict[int, dict]], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for label, curve in curves.items():
        steps = sorted(curve)
        y = [100 * curve[s]["rate"] for s in steps]
        err = [[100 * (curve[s]["rate"] - curve[s]["ci95_low"]) for s in steps],
               [100 * (curve[s]["ci95_high"] - curve[s]["rate"]) for s in steps]]
        ax.errorbar(steps, y, yerr=err, marker="o", capsize=3, label=label)
    ax.set_xlabel("training step (batch 32)")
    ax.set_ylabel("success alone, % (Wilson 95%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--evals", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    curves = {"ShadowHand, 256 points": step_curve(args.evals, "dpu3r_k256"),
              "linker16, 256 points": step_curve(args.evals, "dpu3r_linker16")}
    curves = {k: v for k, v in curves.items() if v}
    result = {"step_curve": {k: {str(s): r for s, r in v.items()} for k, v in curves.items()}}
    lines = ["# DP-U3R alone vs training steps (n = 150 per point: 10 objects x 15 seeded throws)", "",
             "| run | " + " | ".join(str(s) for s in sorted({s for v in curves.values() for s in v})) + " |",
             "|---" * (1 + len({s for v in curves.values() for s in v})) + "|"]
    all_steps = sorted({s for v in curves.values() for s in v})
    for label, curve in curves.items():
        lines.append(f"| {label} | " + " | ".join(fmt(curve[s]) if s in curve else "-" for s in all_steps) + " |")
    base = args.evals / "s6_k1300_2000"
    ours = args.evals / "dpu3r_k256_002000"
    if (base / "episodes.jsonl").exists() and (ours / "episodes.jsonl").exists():
        same = {"1300 points, 2000-step run (session 6; schedule complete)": rate(episodes(base, max_trial=15)),
                "256 points, checkpoint 2000 of the 6000-step run (mid-schedule)": rate(episodes(ours, max_trial=15))}
        short = args.evals / "dpu3r_k256_s2000_002000"
        if (short / "episodes.jsonl").exists():
            same["256 points, 2000-step run (schedule complete)"] = rate(episodes(short, max_trial=15))
        result["points_at_2000_steps"] = same
        lines += ["", "# 1300 vs 256 encoder points after 2000 steps (batch 32), the same 150 seeds", "",
                  "| run | success alone |", "|---|---|"]
        lines += [f"| {k} | {fmt(v)} |" for k, v in same.items()]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "step_curve.json").write_text(json.dumps(result, indent=2) + "\n")
    (args.out / "step_curve.md").write_text("\n".join(lines) + "\n")
    if curves:
        plot(curves, args.out / "step_curve.png")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
