"""Collate session 9's eval-teleop runs (issue 15 with the shipped policy) into tables, target checks, paired
tests and the Pareto picture.

    python results/session9_agency/collate.py /work/s9/evals results/session9_agency
    # reads <evals>/<run>_<part>/results.json (+ episodes.jsonl); a run = `novice`, `expert`, `independent`,
    # `linker16-novice`, ... (parts: `headline`, `guarded`, `secondary`); writes <out>/tables.md, <out>/summary.json and <out>/pareto_all.png
"""
from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

from lerobot_telecatch.stats import mcnemar_exact, paired_outcomes

POLICY = "DP-U3R"
ALONE, PURE, DAIM = f"policy:{POLICY}", "Tele-Pure", f"Tele-Catch({POLICY})"
OURS = {"guarded": f"guarded:{POLICY}", "handover": f"handover:{POLICY}",  # checked against the targets (and
        "daim beta_v=1": f"daim:{POLICY}:beta_v=1"}                         # the paper's mixer at beta_v = 1)
ROWS = [("Still hand", "Still hand"), ("Fixed-time grasp", "Fixed-time grasp"), (PURE, "Tele-Pure"),
        (ALONE, "DP-U3R alone"), (DAIM, "Tele-Catch (`daim`, paper)"), (OURS["handover"], "`handover` (session 6)"),
        (OURS["guarded"], "`guarded` (ours, session 9)"), (f"switch:{POLICY}", "`switch`"),
        (f"forward_diffuse:{POLICY}", "`forward_diffuse`"), (f"teleop:{POLICY}", "`teleop` mixer"),
        (f"daim:{POLICY}:beta_v=1", "`daim` beta_v = 1"), (f"daim:{POLICY}:beta_v=20", "`daim` beta_v = 20")]


def episode_rows(part: Path) -> list[dict]:
    """One eval-teleop output folder's episodes: ``episodes.jsonl`` as written, else the committed, slim
    ``episodes.jsonl.gz`` (NaN read as None)."""
    episodes = part / "episodes.jsonl"
    text = (episodes.read_text() if episodes.exists()
            else gzip.decompress((part / "episodes.jsonl.gz").read_bytes()).decode())
    return [json.loads(line.replace("NaN", "null")) for line in text.splitlines()]


def load_run(evals: Path, run: str) -> tuple[dict, dict]:
    """(results with every part's methods merged, {method: {(object, seed): success}}) of one run."""
    results, outcomes = None, {}
    for part in sorted(evals.glob(f"{run}_*")):
        r = json.loads((part / "results.json").read_text())
        if results is None:
            results = r
        else:  # a method in two parts (a secondary n = 100 row re-run at n = 300): the larger run's
            results["methods"].update({k: m for k, m in r["methods"].items() if k not in results["methods"]
                                       or m["mean"]["trials"] > results["methods"][k]["mean"]["trials"]})
        for row in episode_rows(part):
            seen = outcomes.setdefault(row["method"], {})
            throw = (row["object"], row["seed"])
            if throw in seen and seen[throw] != bool(row["success"]):  # the same throw must give the same catch
                raise ValueError(f"{run}: {row['method']} on {throw} differs between parts")
            seen[throw] = bool(row["success"])
    return results, outcomes


def _agency(m: dict, key: str, scale: float = 1.0, digits: int = 3) -> str:
    c = m["agency"].get(key)
    return "-" if not c or not c["n"] else f"{scale * c['mean']:.{digits}f}"


def table(methods: dict) -> list[str]:
    lines = ["| method | n | success [95% CI] | ref_distance_flight | ref_distance_hold | intent_error (mm) |",
             "|---|---|---|---|---|---|"]
    for key, name in ROWS:
        if key in methods:
            m, mean = methods[key], methods[key]["mean"]
            lines.append(f"| {name} | {mean['trials']} | {100 * mean['rate']:.1f} [{100 * mean['ci95_low']:.1f}, "
                         f"{100 * mean['ci95_high']:.1f}] | {_agency(m, 'ref_distance_flight')} | "
                         f"{_agency(m, 'ref_distance_hold')} | {_agency(m, 'intent_error', 1000, 1)} |")
    return lines


def paired(outcomes: dict, first: str, second: str) -> dict | None:
    if first not in outcomes or second not in outcomes:
        return None
    n, only_first, only_second = paired_outcomes(outcomes[first], outcomes[second])
    return {"first": first, "second": second, "n": n, "only_first": only_first, "only_second": only_second,
            "p": mcnemar_exact(only_first, only_second)}


def checks(methods: dict, outcomes: dict, mixer: str) -> dict | None:
    """The issue's targets for one of our mixers against the policy alone, Tele-Pure and `daim`."""
    ours = OURS[mixer]
    if not all(k in methods for k in (ours, ALONE, PURE, DAIM)):
        return None
    rate = lambda k: 100 * methods[k]["mean"]["rate"]
    ag = lambda k, metric: methods[k]["agency"][metric]["mean"]
    best = max(rate(PURE), rate(ALONE))
    out = {"mixer": mixer, "success": rate(ours), "best_of_pure_and_alone": best, "margin": rate(ours) - best,
           "success_met": rate(ours) >= best - 2, "daim": rate(DAIM), "vs_daim_met": rate(ours) >= rate(DAIM),
           "ref_hold_ratio": ag(ours, "ref_distance_hold") / ag(ALONE, "ref_distance_hold"),
           "paired_vs_alone": paired(outcomes, ALONE, ours), "paired_vs_pure": paired(outcomes, PURE, ours),
           "paired_vs_daim": paired(outcomes, DAIM, ours)}
    out["ref_hold_met"] = out["ref_hold_ratio"] <= 0.3
    if "intent_error" in methods[ours]["agency"]:
        out["intent_ratio"] = ag(ours, "intent_error") / ag(ALONE, "intent_error")
        out["intent_met"] = out["intent_ratio"] <= 0.5
    return out


def check_lines(c: dict) -> list[str]:
    ok = lambda b: "met" if b else "MISSED"
    lines = [f"- `{c['mixer']}` success {c['success']:.1f} vs max(Tele-Pure, alone) {c['best_of_pure_and_alone']:.1f}: "
             f"{c['margin']:+.1f} points (>= -2: {ok(c['success_met'])}); vs `daim` {c['daim']:.1f}: "
             f"{c['success'] - c['daim']:+.1f} ({ok(c['vs_daim_met'])})",
             f"- `{c['mixer']}` ref_distance_hold / alone = {c['ref_hold_ratio']:.2f} (<= 0.3: {ok(c['ref_hold_met'])})"]
    if "intent_ratio" in c:
        lines.append(f"- `{c['mixer']}` intent_error / alone = {c['intent_ratio']:.2f} (<= 0.5: {ok(c['intent_met'])})")
    for key in ("paired_vs_alone", "paired_vs_pure", "paired_vs_daim"):
        p = c[key]
        if p:
            lines.append(f"- paired with {p['first']} on {p['n']} throws: `{c['mixer']}` caught {p['only_second']} "
                         f"it dropped, it caught {p['only_first']} `{c['mixer']}` dropped; exact McNemar p "
                         + ("< 0.001" if p["p"] < 0.001 else f"= {p['p']:.3f}"))
    return lines


def main(evals: str, out: str) -> None:
    from lerobot_telecatch.viz.pareto import pareto_grid

    evals_dir, out_dir = Path(evals), Path(out)
    runs = sorted({p.name.rsplit("_", 1)[0] for p in evals_dir.glob("*_*") if (p / "results.json").exists()})
    md, summary, pictures = [], {}, {}
    for run in runs:
        results, outcomes = load_run(evals_dir, run)
        cfg = results["config"]
        title = f"{cfg['hand']}, operator `{cfg['operator']}`"
        md += [f"\n#### {title}\n", *table(results["methods"]), ""]
        summary[run] = {"config": {k: cfg[k] for k in ("hand", "operator", "trials", "seed", "intent", "policies")},
                        "methods": {k: {"mean": m["mean"], "agency": m["agency"]} for k, m in results["methods"].items()},
                        "checks": {}}
        for mixer in OURS:
            c = checks(results["methods"], outcomes, mixer)
            if c:
                summary[run]["checks"][mixer] = c
                md += check_lines(c)
        pictures[f"{cfg['hand']}, {cfg['operator']}"] = results
    (out_dir / "tables.md").write_text("\n".join(md).lstrip() + "\n")
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    if pictures:
        pareto_grid(pictures, out_dir / "pareto_all.png")
    print("\n".join(md))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
