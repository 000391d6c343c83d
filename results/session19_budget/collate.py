"""Collate session 19's eval-teleop runs (issue 15: `adaptive` with a say budget) with session 15's collate (itself
session 9's tables code): per-profile tables, the target checks for both `adaptive` rows, paired tests (the two
`adaptive` rows against each other too), the Pareto picture, and what each `adaptive` row learnt.

    python results/session19_budget/collate.py /work/s19/run/evals results/session19_budget
    # reads <evals>/<run>_<part>/ (run = shadow-expert, ..., part a / b: PROTOCOL.md section 3); writes
    # <out>/tables.md, <out>/summary.json and <out>/pareto_all.png
"""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

SESSION15 = Path(__file__).resolve().parents[1] / "session15_adaptive" / "collate.py"
_spec = importlib.util.spec_from_file_location("session15_collate", SESSION15)
s15 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(s15)
collate = s15.collate

BUDGET = f"adaptive:say_budget=0.02:{s15.P}"
collate.OURS.clear()
collate.OURS.update({"adaptive": s15.ADAPTIVE, "adaptive say_budget=0.02": BUDGET})
collate.ROWS.append((BUDGET, "`adaptive` say_budget = 0.02 (ours, session 19)"))
LABELS = {s15.ADAPTIVE: "adaptive", BUDGET: "adaptive say_budget=0.02"}


def run_episodes(evals: Path, run: str) -> list[dict]:
    """Every episode of one run's parts (a method runs in one part, in the order it ran)."""
    return [r for part in sorted(evals.glob(f"{run}_*")) for r in collate.episode_rows(part)]


def episodes_of(evals: Path, run: str, method: str) -> list[dict]:
    """One method's episodes of one run, in the order they ran."""
    return [r for r in run_episodes(evals, run) if r["method"] == method]


def budget_lines(run: str, outcomes: dict) -> tuple[list[str], dict | None]:
    """The two `adaptive` rows paired on the same throws."""
    p = collate.paired(outcomes, s15.ADAPTIVE, BUDGET)
    if not p:
        return [], None
    pv = "< 0.001" if p["p"] < 0.001 else f"= {p['p']:.3f}"
    return [f"- {run}: on {p['n']} throws `adaptive` say_budget = 0.02 caught {p['only_second']} that `adaptive` "
            f"(session 15) dropped, and dropped {p['only_first']} it caught; exact McNemar p {pv}"], p


if __name__ == "__main__":
    evals, out = Path(sys.argv[1]), Path(sys.argv[2])
    collate.main(sys.argv[1], sys.argv[2])
    runs = sorted({p.name.rsplit("_", 1)[0] for p in evals.glob("*_*") if (p / "results.json").exists()})
    learnt, paired, summary = [], [], json.loads((out / "summary.json").read_text())
    for run in runs:
        lines, p = budget_lines(run, collate.load_run(evals, run)[1])
        paired += lines
        summary[run]["budget_vs_adaptive"] = p
        for method, label in LABELS.items():
            rows = episodes_of(evals, run, method)
            if rows:
                summary[run][f"learnt {label}"] = s15.learnt(rows)
                learnt += [line.replace("- `adaptive` on", f"- `{label}` on")
                           for line in s15.learnt_lines(run, summary[run][f"learnt {label}"])]
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    tables = out / "tables.md"
    tables.write_text(tables.read_text() + "\n#### The say budget against session 15's `adaptive`, throw by throw\n\n"
                      + "\n".join(paired) + "\n\n#### What each `adaptive` row learnt\n\n" + "\n".join(learnt) + "\n")
    print("\n".join(paired + learnt))
