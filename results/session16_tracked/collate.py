"""Collate session 16's tracked-setting runs (issue 14, PROTOCOL.md) into tables.md, summary.json and
success_by_backbone.png.

    python results/session16_tracked/collate.py [<evals folder> [<tag>]]

Reads ``<evals>/<run>_{train,unseen}/results.json`` and ``episodes.jsonl(.gz)`` (telecatch eval-teleop),
``mse/mse.json`` (telecatch eval-mse) and ``probe/probe.json`` (telecatch probe) under this folder. Runs of
one object set must share seed, trials, operator and objects (checked): their rows are the same throws.
"""
from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

from lerobot_telecatch.stats import mcnemar_exact, paired_outcomes

HERE = Path(__file__).resolve().parent
POLICIES = ("DP", "DP3", "DP-U3R", "DP-U3R palm", "DP3 palm")   # eval-teleop labels "policy:<name>"
PASSIVE = ("Still hand", "Fixed-time grasp", "Tele-Pure")


def load(evals: Path, objects: str) -> tuple[dict, dict]:
    """({method: result}, {method: {(object, seed): success}}) of every run on one object set."""
    methods, outcomes, key = {}, {}, None
    for path in sorted(evals.glob(f"*_{objects}/results.json")):
        res = json.loads(path.read_text())
        c = res["config"]
        k = (c["hand"], c["seed"], c["trials"], c["operator"], tuple(c["objects"]))
        if key is not None and k != key:
            sys.exit(f"{path}: hand/seed/trials/operator/objects {k} differ from the other runs' {key}")
        key = k
        methods.update(res["methods"])
        ep_file = next(p for p in (path.parent / "episodes.jsonl", path.parent / "episodes.jsonl.gz") if p.exists())
        opener = gzip.open if ep_file.suffix == ".gz" else open
        with opener(ep_file, "rt") as f:
            for line in f:
                e = json.loads(line)
                outcomes.setdefault(e["method"], {})[(e["object"], e["seed"])] = bool(e["success"])
    return methods, outcomes


def mcnemar(a: dict, b: dict) -> tuple[int, int, float]:
    """(a caught / b dropped, b caught / a dropped, exact two-sided p) on the shared throws."""
    _, only_a, only_b = paired_outcomes(a, b)
    return only_a, only_b, mcnemar_exact(only_a, only_b)


def p_text(p: float) -> str:
    return "p < 0.001" if p < 0.001 else f"p = {p:.3f}"


def cell(m: dict) -> str:
    r = m["mean"]
    return f"{100 * r['rate']:.1f} [{100 * r['ci95_low']:.1f}, {100 * r['ci95_high']:.1f}] ({r['successes']}/{r['trials']})"


def rows_of(methods: dict) -> list[tuple[str, dict]]:
    """Passive rows, the policies alone, then any other method (Tele-Catch) under its own label."""
    out = [(label, methods[label]) for label in PASSIVE if label in methods]
    out += [(name, methods[f"policy:{name}"]) for name in POLICIES if f"policy:{name}" in methods]
    shown = set(PASSIVE) | {f"policy:{n}" for n in POLICIES}
    return out + [(label, m) for label, m in methods.items() if label not in shown]


def success_table(methods: dict) -> str:
    rows = rows_of(methods)
    objects = list(rows[0][1]["objects"])
    lines = ["| method | " + " | ".join(objects) + " | mean [95% CI] (n) |", "|---" * (len(objects) + 2) + "|"]
    for label, m in rows:
        lines.append(f"| {label} | " + " | ".join(f"{100 * m['objects'][o]['rate']:.1f}" for o in objects)
                     + f" | {cell(m)} |")
    return "\n".join(lines) + "\n"


def judge(methods: dict, outcomes: dict, u3r: str) -> dict:
    """Issue 14's success target for one DP-U3R row: >= DP + 10 with separated intervals, and >= DP3."""
    m, dp, dp3 = (methods.get(f"policy:{n}") for n in (u3r, "DP", "DP3"))
    if m is None or dp is None or dp3 is None:
        return {}
    r, r_dp, r_dp3 = m["mean"], dp["mean"], dp3["mean"]
    out = {"rate": r["rate"], "vs_dp_points": 100 * (r["rate"] - r_dp["rate"]),
           "separated_from_dp": r["ci95_low"] > r_dp["ci95_high"], "vs_dp3_points": 100 * (r["rate"] - r_dp3["rate"])}
    out["met"] = out["vs_dp_points"] >= 10 and out["separated_from_dp"] and out["vs_dp3_points"] >= 0
    for other in ("DP", "DP3", "DP-U3R"):
        if other != u3r and f"policy:{other}" in outcomes:
            out[f"paired_{other}"] = mcnemar(outcomes[f"policy:{u3r}"], outcomes[f"policy:{other}"])
    return out


def verdict_lines(name: str, j: dict) -> list[str]:
    if not j:
        return []
    lines = [f"- {name}: {100 * j['rate']:.1f}%, vs DP {j['vs_dp_points']:+.1f} points (intervals "
             f"{'separated' if j['separated_from_dp'] else 'overlap'}), vs DP3 {j['vs_dp3_points']:+.1f}: target "
             f"{'met' if j['met'] else 'MISSED'}"]
    for k, (a, b, p) in ((k, v) for k, v in j.items() if k.startswith("paired_")):
        lines.append(f"  - paired with {k[7:]}: {name} caught {a} it dropped, it caught {b} {name} dropped; "
                     f"exact McNemar {p_text(p)}")
    return lines


MSE_RUNS = {"DP": "/dp/", "DP3": "/dp3/", "DP-U3R": "/dpu3r_world/", "DP-U3R palm": "/dpu3r_palm/",
            "DP3 palm": "/dp3_palm/"}  # eval-mse rows by their checkpoint folder


def mse_ordering(rep: dict, runs: dict | None = None) -> dict:
    """Per metric and DP-U3R row: on how many objects DP > DP3 > that DP-U3R (issue 14's Table 2 target)."""
    by_name = {name: next(p for p in rep["policies"].values() if part in p["path"]) for name, part in (runs or MSE_RUNS).items()
               if any(part in p["path"] for p in rep["policies"].values())}
    out = {}
    for u3r in ("DP-U3R", "DP-U3R palm"):
        for metric in ("noise_mse", "target_mse", "action_mse"):
            objs = by_name["DP"]["per_object"]
            n = sum(by_name["DP"]["per_object"][o][metric] > by_name["DP3"]["per_object"][o][metric]
                    > by_name[u3r]["per_object"][o][metric] for o in objs)
            out[f"{u3r}:{metric}"] = {"objects_ordered": n, "of": len(objs),
                                      "means": {k: v["mean"][metric] for k, v in by_name.items()}}
    return out


def mse_table() -> tuple[str, dict]:
    path = HERE / "mse" / "mse.json"
    if not path.exists():
        return "", {}
    rep = json.loads(path.read_text())
    order = mse_ordering(rep)
    lines = [(HERE / "mse" / "mse.md").read_text(), "",
             "DP > DP3 > DP-U3R (issue 14: >= 8 of 10 objects), per metric:", ""]
    lines += [f"- {k}: {v['objects_ordered']} of {v['of']}" for k, v in order.items()]
    return "\n".join(lines) + "\n", {"ordering": order}


def plot(summary: dict, out: Path, hand: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    names = [n for n in PASSIVE + POLICIES if any(n in summary[s] for s in summary)]
    width = 0.38
    for i, objects in enumerate(summary):
        xs = [j + (i - 0.5) * width for j in range(len(names))]
        vals = [summary[objects].get(n) for n in names]
        rates = [100 * v["rate"] if v else 0 for v in vals]
        err = [[100 * (v["rate"] - v["ci95_low"]) if v else 0 for v in vals],
               [100 * (v["ci95_high"] - v["rate"]) if v else 0 for v in vals]]
        ax.bar(xs, rates, width, yerr=err, capsize=3, label=f"{objects} objects (n = {vals[0]['trials']})")
    ax.set_xticks(range(len(names)), names, rotation=20)
    ax.set_ylabel("success % (Wilson 95% CI)")
    ax.set_title(f"Tracked setting, {hand}, novice operator for Tele-Pure (session 16, seed 200)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def main(evals: Path, tag: str = "") -> None:
    """``tag`` (e.g. ``linker16``): a second hand's runs, written to ``tables_<tag>.md`` / ``summary_<tag>.json``
    without the ShadowHand-only Table 2 and probes."""
    suffix = f"_{tag}" if tag else ""
    parts, summary = [], {"targets": {}}
    rates = {}
    for objects in ("train", "unseen"):
        methods, outcomes = load(evals, objects)
        if not methods:
            continue
        parts += [f"### {objects} objects\n", success_table(methods)]
        rates[objects] = {label: m["mean"] for label, m in rows_of(methods)}
        for u3r in ("DP-U3R", "DP-U3R palm"):
            j = judge(methods, outcomes, u3r)
            parts += verdict_lines(u3r, j)
            summary["targets"][f"{objects}:{u3r}"] = j
        for x, y in (("policy:DP3 palm", "policy:DP3"), ("policy:DP3 palm", "policy:DP-U3R palm"),
                     ("policy:DP3 palm", "policy:DP-U3R"), ("Tele-Catch(DP-U3R palm)", "policy:DP-U3R palm"),
                     ("Tele-Catch(DP-U3R palm)", "Tele-Pure")):
            if x in outcomes and y in outcomes:
                a, b, p = mcnemar(outcomes[x], outcomes[y])
                parts.append(f"- {x} paired with {y}: caught {a} it dropped, it caught {b} {x} dropped; "
                             f"exact McNemar {p_text(p)}")
        parts.append("")
    summary["success"] = rates
    md, mse = mse_table() if not tag else ("", {})
    if md:
        parts += ["### Table 2 (tracked, held-out episodes)\n", md]
        summary["mse"] = mse
    probe = HERE / "probe" / "probe.md"
    if probe.exists() and not tag:
        parts += ["### Probes\n", probe.read_text()]
    (HERE / f"tables{suffix}.md").write_text("\n".join(parts) + "\n")
    (HERE / f"summary{suffix}.json").write_text(json.dumps(summary, indent=2, default=str))
    if rates:
        plot(rates, HERE / f"success_by_backbone{suffix}.png", tag or "shadow")
    print("\n".join(parts))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "evals", sys.argv[2] if len(sys.argv) > 2 else "")
