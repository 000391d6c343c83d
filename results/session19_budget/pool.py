"""The pool of session 19's two throw sets (PROTOCOL.md section 6): per profile and method, success over both sets
(n = 600, Wilson 95% CI), the target checks on the pool, and the two `adaptive` rows paired on all 600 throws.

    python results/session19_budget/pool.py results/session19_budget/evals results/session19_budget/seed400/evals \
        results/session19_budget/pooled.md
    # per-episode means pooled over the episodes that have them, as eval-teleop averages one set
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from collate import run_episodes  # this folder's collate (session 9's episode reader)
from lerobot_telecatch.stats import mcnemar_exact, paired_outcomes, wilson_interval

P = "DP-U3R"
ALONE, PURE, DAIM = f"policy:{P}", "Tele-Pure", f"Tele-Catch({P})"
ADAPTIVE, BUDGET = f"adaptive:{P}", f"adaptive:say_budget=0.02:{P}"
ROWS = [("Still hand", "still hand"), ("Fixed-time grasp", "fixed-time grasp"), (PURE, "Tele-Pure"),
        (ALONE, "DP-U3R alone"), (DAIM, "`daim`"), (ADAPTIVE, "`adaptive` (s15)"),
        (BUDGET, "`adaptive` say_budget = 0.02")]


def mean_of(rows: list[dict], key: str) -> float | None:
    values = [r[key] for r in rows if r.get(key) is not None]
    return sum(values) / len(values) if values else None


def method_stats(rows: list[dict]) -> dict:
    caught = sum(bool(r["success"]) for r in rows)
    low, high = wilson_interval(caught, len(rows))
    return {"n": len(rows), "rate": 100 * caught / len(rows), "ci": (100 * low, 100 * high),
            "ref_hold": mean_of(rows, "ref_distance_hold"),
            "intent": mean_of([r for r in rows if r["success"]], "intent_error"),
            "outcomes": {(r["object"], r["seed"]): bool(r["success"]) for r in rows}}


def profile_lines(run: str, rows: list[dict]) -> tuple[list[str], dict]:
    stats = {m: method_stats([r for r in rows if r["method"] == m]) for m, _ in ROWS
             if any(r["method"] == m for r in rows)}
    best = max(stats[PURE]["rate"], stats[ALONE]["rate"])
    lines, summary = [f"| {run} | " + " | ".join(f"{stats[m]['rate']:.1f}" for m, _ in ROWS[:5])], {}
    for m in (ADAPTIVE, BUDGET):
        s = stats[m]
        check = {"rate": s["rate"], "ci": s["ci"], "n": s["n"], "margin": s["rate"] - best,
                 "vs_daim": s["rate"] - stats[DAIM]["rate"], "hold_ratio": s["ref_hold"] / stats[ALONE]["ref_hold"],
                 "intent_ratio": s["intent"] / stats[ALONE]["intent"]}
        summary[m] = check
        lines[0] += (f" | {s['rate']:.1f} [{s['ci'][0]:.1f}, {s['ci'][1]:.1f}] | {check['margin']:+.1f} "
                     f"({'met' if check['margin'] >= -2 else 'MISSED'}) | {check['hold_ratio']:.2f} | {check['intent_ratio']:.2f}")
    n, only_adaptive, only_budget = paired_outcomes(stats[ADAPTIVE]["outcomes"], stats[BUDGET]["outcomes"])
    summary["paired"] = {"n": n, "only_adaptive": only_adaptive, "only_budget": only_budget,
                         "p": mcnemar_exact(only_adaptive, only_budget)}
    lines[0] += f" | {only_budget} / {only_adaptive}, p = {summary['paired']['p']:.2f} |"
    summary["n"] = {m: s["n"] for m, s in stats.items()}
    return lines, summary


def main(first: str, second: str, out: str) -> None:
    runs = sorted({p.name.rsplit("_", 1)[0] for p in Path(first).glob("*_*")})
    head = ("| profile (n = {n} per row) | " + " | ".join(name for _, name in ROWS[:5])
            + " | `adaptive` (s15) [95% CI] | vs max | hold / alone | intent / alone"
            + " | **budget** [95% CI] | vs max | hold / alone | intent / alone | only budget / only s15 caught |")
    lines, summary = [], {}
    for run in runs:
        rows = run_episodes(Path(first), run) + run_episodes(Path(second), run)
        more, summary[run] = profile_lines(run, rows)
        lines += more
    n = sorted({c for s in summary.values() for c in s["n"].values()})
    head = head.format(n=" / ".join(map(str, n)))
    lines = [head, "|" + "---|" * (head.count("|") - 1)] + lines
    Path(out).write_text("\n".join(lines) + "\n")
    Path(out).with_suffix(".json").write_text(json.dumps(summary, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main(*sys.argv[1:4])
