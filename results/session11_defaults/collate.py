"""Collate session 11's linker16 evaluations (issue 13: DP-U3R on the bounded expert's data) with session 7's
and 10's linker16 runs on the same 300 throws: per-object table, paired tests, the target.

    python results/session11_defaults/collate.py results/session11_defaults
    # reads <out>/evals/<run>/episodes.jsonl.gz (this session) and results/session10_policies/evals/<run>/
    # (session 7's 6,000-step and session 10's 12,000-step runs); writes <out>/tables.md and <out>/summary.json
"""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

from lerobot_telecatch.stats import Rate, mcnemar_exact, paired_outcomes

ALONE = "policy:DP-U3R"
BASELINES = ("Still hand", "Fixed-time grasp")
SESSION10 = Path(__file__).resolve().parents[1] / "session10_policies" / "evals"
RUNS = [  # (folder, where, label); every row evaluated under MuJoCo 4.1.0
    ("linker16_shipped", SESSION10, "Gaussian expert's data, 6,000 steps (session 7)"),
    ("linker16_12k", SESSION10, "Gaussian expert's data, 12,000 steps (`dp_u3r_linker16`, session 10)"),
    ("linker16_beta_6k_mj410", None, "Beta expert's data, 6,000 steps (`dp_u3r_linker16_beta`)"),
    ("linker16_beta_6k_mj420data", None, "Beta expert's data collected under MuJoCo 4.2.0, 6,000 steps (replicate)"),
]
SHIPPED_CANDIDATE, COMPARATORS = "linker16_beta_6k_mj410", ("linker16_shipped", "linker16_12k", "linker16_beta_6k_mj420data")
TARGET = 0.75   # issue 13: DP-U3R alone, linker16

_spec = importlib.util.spec_from_file_location("session10_collate", SESSION10.parent / "collate.py")
_session10 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_session10)
episodes, outcomes = _session10.episodes, _session10.outcomes   # its readers of the committed result files


def row(label: str, result: dict, objects: list[str]) -> str:
    per = [100 * sum(v for (o, _), v in result.items() if o == name) / sum(1 for (o, _) in result if o == name)
           for name in objects]
    return f"| {label} | " + " | ".join(f"{p:.1f}" for p in per) + f" | {Rate(sum(result.values()), len(result)).fmt()} |"


def main(out: Path) -> None:
    found = {name: episodes((where or out / "evals") / name) for name, where, _ in RUNS
             if ((where or out / "evals") / name).exists()}
    first = next(iter(found.values()))
    objects = sorted({r["object"] for r in first}, key=[r["object"] for r in first].index)
    lines = ["## linker16: DP-U3R alone (n = 300 per row, the headline throws `--trials=30 --seed=0`, MuJoCo 4.1.0)", "",
             "| method | " + " | ".join(objects) + " | mean [95% CI] (n) |", "|---" * (len(objects) + 2) + "|"]
    for base in BASELINES:
        rates = [outcomes(r, base) for r in found.values() if outcomes(r, base)]
        lines.append(row(base, rates[0], objects))
    alone = {name: outcomes(rows, ALONE) for name, rows in found.items()}
    summary = {name: {"successes": sum(res.values()), "trials": len(res)} for name, res in alone.items()}
    for name, _, label in RUNS:
        if name in alone:
            lines.append(row(label, alone[name], objects))
    lines.append("")
    for other in COMPARATORS:
        if SHIPPED_CANDIDATE in alone and other in alone:
            shared, only_new, only_other = paired_outcomes(alone[SHIPPED_CANDIDATE], alone[other])
            p = mcnemar_exact(only_new, only_other)
            summary[f"{SHIPPED_CANDIDATE}_vs_{other}"] = {"shared": shared, "only_first": only_new,
                                                          "only_second": only_other, "mcnemar_p": p}
            lines.append(f"- `{SHIPPED_CANDIDATE}` vs `{other}` on {shared} shared throws: {only_new} caught only by the "
                         f"first, {only_other} only by the second (exact McNemar p = {p:.3g})")
    if SHIPPED_CANDIDATE in summary:
        s = summary[SHIPPED_CANDIDATE]
        met = s["successes"] / s["trials"] >= TARGET
        lines.append(f"- target DP-U3R alone >= {100 * TARGET:.0f}%: {100 * s['successes'] / s['trials']:.1f}% "
                     f"({'met' if met else 'MISSED'})")
    (out / "tables.md").write_text("\n".join(lines) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
