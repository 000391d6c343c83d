"""Collate session 10's policy evaluations (issue 13: the steps axis beyond 8,000) into per-object tables, the
paired comparison with the shipped policy on the same throws, and the targets.

    python results/session10_policies/collate.py <evals> results/session10_policies
    # reads <evals>/<run>/episodes.jsonl (or the committed episodes.jsonl.gz): shadow_shipped, shadow_12k,
    # linker16_shipped, linker16_12k, shadow_gauss_s2000, shadow_beta_s2000; writes <out>/tables.md, summary.json
"""
from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

from lerobot_telecatch.stats import Rate, mcnemar_exact, paired_outcomes

ALONE = "policy:DP-U3R"
BASELINES = ("Still hand", "Fixed-time grasp")
RUNS = {"shadow": [("shadow_shipped", "shipped `dp_u3r_shadow` (8,000 steps)"), ("shadow_12k", "12,000 steps")],
        "linker16": [("linker16_shipped", "session 7's `dp_u3r_linker16` (6,000 steps)"),
                     ("linker16_12k", "12,000 steps (shipped from session 10)")],
        "shadow, 2,000 steps, by expert": [("shadow_gauss_s2000", "the Gaussian expert's data (session 7's run)"),
                                           ("shadow_beta_s2000", "the Beta expert's data")]}
TARGETS = {"shadow": (0.90, 0.75), "linker16": (0.75, None),  # (mean alone, lowest object) of issue 13
           "shadow, 2,000 steps, by expert": (0.90, 0.75)}


def episodes(folder: Path) -> list[dict]:
    plain = folder / "episodes.jsonl"
    text = plain.read_text() if plain.exists() else gzip.decompress((folder / "episodes.jsonl.gz").read_bytes()).decode()
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def outcomes(rows: list[dict], method: str) -> dict:
    """{(object, seed): success} of one method."""
    return {(r["object"], r["seed"]): bool(r["success"]) for r in rows if r["method"] == method}


def table_row(label: str, result: dict, objects: list[str]) -> str:
    per = [100 * sum(v for (o, _), v in result.items() if o == name) / max(1, sum(1 for (o, _) in result if o == name))
           for name in objects]
    mean = Rate(sum(result.values()), len(result))
    return f"| {label} | " + " | ".join(f"{p:.1f}" for p in per) + f" | {mean.fmt()} |"


def collate_hand(evals: Path, hand: str) -> tuple[list[str], dict]:
    runs = [(name, label) for name, label in RUNS[hand]
            if (evals / name / "episodes.jsonl").exists() or (evals / name / "episodes.jsonl.gz").exists()]
    if not runs:
        return [], {}
    rows = {name: episodes(evals / name) for name, _ in runs}
    first = rows[runs[0][0]]
    objects = sorted({r["object"] for r in first}, key=[r["object"] for r in first].index)
    lines = [f"## {hand}: DP-U3R alone (n = 300 per row, the headline throws `--trials=30 --seed=0`)", "",
             "| method | " + " | ".join(objects) + " | mean [95% CI] (n) |", "|---" * (len(objects) + 2) + "|"]
    for base in BASELINES:  # from whichever run evaluated them (the same throws)
        found = [outcomes(r, base) for r in rows.values() if outcomes(r, base)]
        if found:
            lines.append(table_row(base, found[0], objects))
    summary = {}
    for name, label in runs:
        res = outcomes(rows[name], ALONE)
        lines.append(table_row(label, res, objects))
        per = {o: sum(v for (ob, _), v in res.items() if ob == o) / sum(1 for (ob, _) in res if ob == o) for o in objects}
        summary[name] = {"successes": sum(res.values()), "trials": len(res), "per_object": per}
    if len(runs) == 2:
        a, b = (outcomes(rows[n], ALONE) for n, _ in runs)
        shared, only_a, only_b = paired_outcomes(a, b)
        p = mcnemar_exact(only_a, only_b)
        summary["paired"] = {"shared_throws": shared, f"only_{runs[0][0]}": only_a, f"only_{runs[1][0]}": only_b,
                             "mcnemar_p": p}
        lines += ["", f"Paired on the same {shared} throws: caught only by {runs[0][1]} {only_a}, only by "
                      f"{runs[1][1]} {only_b} (exact McNemar p = {p:.3f})."]
    goal_mean, goal_min = TARGETS[hand]
    for name, label in runs:
        s = summary[name]
        worst = min(s["per_object"].items(), key=lambda kv: kv[1])
        met = s["successes"] / s["trials"] >= goal_mean and (goal_min is None or worst[1] >= goal_min)
        s["target_met"] = met
        lines.append(f"- {label}: mean {100 * s['successes'] / s['trials']:.1f}% (target >= {100 * goal_mean:.0f}%"
                     + (f", no object below {100 * goal_min:.0f}%" if goal_min else "")
                     + f"), lowest object {worst[0]} {100 * worst[1]:.1f}%: **{'met' if met else 'missed'}**")
    return lines + [""], summary


def main(evals: Path, out: Path) -> None:
    lines, summary = ["# Session 10: DP-U3R alone versus training steps (issue 13)", ""], {}
    for hand in RUNS:
        hand_lines, hand_summary = collate_hand(evals, hand)
        lines += hand_lines
        summary[hand] = hand_summary
    (out / "tables.md").write_text("\n".join(lines) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
