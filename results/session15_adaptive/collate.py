"""Collate session 15's eval-teleop runs (issue 15: the `adaptive` mixer) with session 9's tables code: per-profile
tables, the target checks, paired tests, the Pareto picture, and what the adaptive mixer learnt (arms run, per
third of the session, its judgement against the env's success flag).

    python results/session15_adaptive/collate.py results/session15_adaptive/evals results/session15_adaptive
    # reads <evals>/<run>_<part>/ (run = shadow-expert, ..., part a / b: PROTOCOL.md section 3); writes
    # <out>/tables.md, <out>/summary.json and <out>/pareto_all.png
"""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

SESSION9 = Path(__file__).resolve().parents[1] / "session9_agency" / "collate.py"
_spec = importlib.util.spec_from_file_location("session9_collate", SESSION9)
collate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(collate)

P = collate.POLICY
ADAPTIVE = f"adaptive:{P}"
collate.OURS.clear()
collate.OURS.update({"adaptive": ADAPTIVE, "daim beta_v=1": f"daim:{P}:beta_v=1"})
collate.ROWS[:] = [r for r in collate.ROWS if r[0] not in (f"handover:{P}", f"guarded:{P}")] + [
    (ADAPTIVE, "`adaptive` (ours, session 15)")]


def adaptive_episodes(evals: Path, run: str) -> list[dict]:
    """The adaptive row's episodes of one run, in the order they ran."""
    for part in sorted(evals.glob(f"{run}_*")):
        rows = [r for r in collate.episode_rows(part) if r["method"] == ADAPTIVE]
        if rows:
            return rows
    return []


def learnt(rows: list[dict]) -> dict:
    """Arms run (overall and per third of the session), catches per arm, judged-vs-true agreement."""
    arms = list(dict.fromkeys(r["arm"] for r in rows))
    thirds = [rows[i * len(rows) // 3:(i + 1) * len(rows) // 3] for i in range(3)]
    return {"n": len(rows), "arms": {a: sum(r["arm"] == a for r in rows) for a in arms},
            "caught_per_arm": {a: sum(r["success"] for r in rows if r["arm"] == a) for a in arms},
            "arms_per_third": [{a: sum(r["arm"] == a for r in t) for a in arms} for t in thirds],
            "success_per_third": [100 * sum(r["success"] for r in t) / len(t) for t in thirds],
            "judged_agrees": sum(bool(r["judged_caught"]) == bool(r["success"]) for r in rows)}


def learnt_lines(run: str, s: dict) -> list[str]:
    arms = ", ".join(f"`{a}` {n} ({s['caught_per_arm'][a]} caught)" for a, n in s["arms"].items())
    thirds = "; ".join(", ".join(f"{a} {n}" for a, n in t.items()) + f" -> {r:.1f}%"
                       for t, r in zip(s["arms_per_third"], s["success_per_third"]))
    return [f"- `adaptive` on {run}: arms run {arms}; per third of the session (arms -> success): {thirds}; "
            f"the hook's judgement agreed with the env's success on {s['judged_agrees']} of {s['n']} throws"]


if __name__ == "__main__":
    evals, out = Path(sys.argv[1]), Path(sys.argv[2])
    collate.main(sys.argv[1], sys.argv[2])
    runs = sorted({p.name.rsplit("_", 1)[0] for p in evals.glob("*_*") if (p / "results.json").exists()})
    lines, summary = [], json.loads((out / "summary.json").read_text())
    for run in runs:
        rows = adaptive_episodes(evals, run)
        if rows:
            summary[run]["adaptive_learnt"] = learnt(rows)
            lines += learnt_lines(run, summary[run]["adaptive_learnt"])
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    tables = out / "tables.md"
    tables.write_text(tables.read_text() + "\n#### What `adaptive` learnt\n\n" + "\n".join(lines) + "\n")
    print("\n".join(lines))
