"""Collate issue 15's eval-teleop runs into the BENCHMARKS tables and the target checks.

    python results/session6_agency/collate.py results/session6_agency   # reads <dir>/<operator>_*/results.json
    (writes <dir>/pareto_all.png: success against ref_distance_hold and intent_error, one row per operator)
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

POLICY = "DP-U3R"
ROWS = [("Still hand", "Still hand"), ("Fixed-time grasp", "Fixed-time grasp"), ("Tele-Pure", "Tele-Pure"),
        (f"policy:{POLICY}", "DP-U3R alone"), (f"Tele-Catch({POLICY})", "Tele-Catch (daim, paper)"),
        (f"handover:{POLICY}", "handover (ours)"),
        (f"handover:hold_hand_alpha=0:{POLICY}", "handover, policy keeps the grip (variant)"),
        (f"switch:{POLICY}", "switch"),
        (f"forward_diffuse:{POLICY}", "forward_diffuse"), (f"teleop:{POLICY}", "teleop mixer"),
        (f"daim:{POLICY}:beta_v=1", "daim beta_v=1"), (f"daim:{POLICY}:beta_v=20", "daim beta_v=20")]


def cell(a: dict, key: str, scale: float = 1.0, digits: int = 3) -> str:
    c = a.get(key)
    return "-" if not c or not c["n"] else f"{scale * c['mean']:.{digits}f}"


def table(methods: dict) -> list[str]:
    lines = ["| method | n | success [95% CI] | ref_distance_flight | ref_distance_hold | intent_error (mm) |",
             "|---|---|---|---|---|---|"]
    for key, name in ROWS:
        if key not in methods:
            continue
        m = methods[key]
        mean, a = m["mean"], m["agency"]
        lines.append(f"| {name} | {mean['trials']} | {100 * mean['rate']:.1f} [{100 * mean['ci95_low']:.1f}, "
                     f"{100 * mean['ci95_high']:.1f}] | {cell(a, 'ref_distance_flight')} | {cell(a, 'ref_distance_hold')} "
                     f"| {cell(a, 'intent_error', 1000, 1)} |")
    return lines


def checks(methods: dict) -> list[str]:
    rate = lambda k: 100 * methods[k]["mean"]["rate"]
    ag = lambda k, m: methods[k]["agency"][m]["mean"]
    ours, pol, pure, daim = f"handover:{POLICY}", f"policy:{POLICY}", "Tele-Pure", f"Tele-Catch({POLICY})"
    if not all(k in methods for k in (ours, pol, pure, daim)):
        return []
    best = max(rate(pure), rate(pol))
    out = [f"- success: handover {rate(ours):.1f} vs max(Tele-Pure {rate(pure):.1f}, policy {rate(pol):.1f}) = "
           f"{best:.1f}: {rate(ours) - best:+.1f} points (target >= -2: {'met' if rate(ours) >= best - 2 else 'MISSED'}); "
           f"vs daim {rate(daim):.1f}: {rate(ours) - rate(daim):+.1f} ({'met' if rate(ours) >= rate(daim) else 'MISSED'})",
           f"- ref_distance_hold: handover / policy alone = {ag(ours, 'ref_distance_hold'):.3f} / "
           f"{ag(pol, 'ref_distance_hold'):.3f} = {ag(ours, 'ref_distance_hold') / ag(pol, 'ref_distance_hold'):.2f} "
           f"(target <= 0.3)"]
    if "intent_error" in methods[ours]["agency"]:
        r = ag(ours, "intent_error") / ag(pol, "intent_error")
        out.append(f"- intent_error: handover / policy alone = {1000 * ag(ours, 'intent_error'):.1f} / "
                   f"{1000 * ag(pol, 'intent_error'):.1f} mm = {r:.2f} (target <= 0.5)")
    return out


def merged(op_dir: Path, operator: str) -> dict:
    """The headline run's results with the secondary and variant runs' methods added (same seeds)."""
    results = json.loads((op_dir / "results.json").read_text())
    for extra in ("secondary", "variant"):
        path = op_dir.parent / f"{operator}_{extra}" / "results.json"
        if path.exists():
            results["methods"].update(json.loads(path.read_text())["methods"])
    return results


def main(root: str) -> None:
    from lerobot_telecatch.viz.pareto import pareto_grid

    runs = {}
    for op_dir in sorted(Path(root).glob("*_headline")):
        operator = op_dir.name[: -len("_headline")]
        runs[f"operator {operator}"] = merged(op_dir, operator)
        methods = runs[f"operator {operator}"]["methods"]
        print(f"\n#### operator `{operator}`\n")
        print("\n".join(table(methods)))
        print()
        print("\n".join(checks(methods)))
    if runs:
        pareto_grid(runs, Path(root) / "pareto_all.png")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/session6_agency")
