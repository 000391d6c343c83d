"""Collate session 8's evaluations (issue 14) into README tables, results.json and success_by_setting.png.

    python results/session8_pointclouds/collate.py

Reads evals/<setting>_<objects>_<part>/results.json (telecatch eval-teleop), mse/<setting>/mse.json
(telecatch eval-mse) and probe/probe.json (telecatch probe) under this folder. Runs of one setting and
object set must share the seed, trials, operator and objects (checked): their rows are the same throws.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BACKBONES = ("DP", "DP3", "DP-U3R")
SETTINGS = ("privileged", "tracked")


def load_runs(objects: str) -> dict[str, dict]:
    """{setting: {method label: method result}} for one object set ("train" / "unseen")."""
    out: dict[str, dict] = {}
    for setting in SETTINGS:
        runs = sorted((HERE / "evals").glob(f"{setting}_{objects}_*/results.json"))
        methods, key = {}, None
        for path in runs:
            res = json.loads(path.read_text())
            c = res["config"]
            k = (c["seed"], c["trials"], c["operator"], tuple(c["objects"]))
            if key is not None and k != key:
                sys.exit(f"{path}: seed/trials/operator/objects {k} differ from the other runs' {key}")
            key = k
            methods.update(res["methods"])
        if methods:
            out[setting] = methods
    return out


def _cell(rate: dict) -> str:
    return (f"{100 * rate['rate']:.1f} [{100 * rate['ci95_low']:.1f}, {100 * rate['ci95_high']:.1f}] "
            f"({rate['successes']}/{rate['trials']})")


def success_table(runs: dict[str, dict]) -> str:
    objects = list(next(iter(next(iter(runs.values())).values()))["objects"])
    lines = ["| setting | method | " + " | ".join(objects) + " | mean [95% CI] (n) |",
             "|---" * (len(objects) + 3) + "|"]
    for setting, methods in runs.items():
        for label, m in methods.items():
            cells = [f"{100 * m['objects'][o]['rate']:.1f}" for o in objects]
            lines.append(f"| {setting} | {label} | " + " | ".join(cells) + f" | {_cell(m['mean'])} |")
    return "\n".join(lines) + "\n"


def mse_section() -> tuple[str, dict]:
    lines, summary = [], {}
    for setting in SETTINGS:
        path = HERE / "mse" / setting / "mse.json"
        if not path.exists():
            continue
        rep = json.loads(path.read_text())
        pols = rep["policies"]
        objects = list(next(iter(pols.values()))["per_object"])
        lines += [f"**{setting}** (denoised-action MSE, action units, val split; noise-prediction MSE in brackets)", "",
                  "| policy | " + " | ".join(objects) + " | mean |", "|---" * (len(objects) + 2) + "|"]
        for name, r in pols.items():
            cells = [f"{r['per_object'][o]['action_mse']:.4f} ({r['per_object'][o]['noise_mse']:.3f})" for o in objects]
            lines.append(f"| {name} | " + " | ".join(cells) + f" | {r['mean']['action_mse']:.4f} "
                         f"({r['mean']['noise_mse']:.3f}) |")
        if all(b in pols for b in BACKBONES):
            for metric in ("action_mse", "noise_mse"):
                k = sum(pols["DP"]["per_object"][o][metric] > pols["DP3"]["per_object"][o][metric]
                        > pols["DP-U3R"]["per_object"][o][metric] for o in objects)
                summary[f"{setting}_{metric}_ordering_objects"] = k
                lines.append(f"\n{metric}: ordering DP > DP3 > DP-U3R holds on {k} of {len(objects)} objects.")
        lines.append("")
    return "\n".join(lines), summary


def plot(train: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(8, 4.2))
    width = 0.2
    groups = [("policy:{}", "alone"), ("Tele-Catch({})", "Tele-Catch")]
    x = np.arange(len(BACKBONES))
    i = 0
    for setting, methods in train.items():
        for pattern, kind in groups:
            rates = [methods.get(pattern.format(b), {}).get("mean") for b in BACKBONES]
            val = [100 * r["rate"] if r else np.nan for r in rates]
            err = [[100 * (r["rate"] - r["ci95_low"]) if r else 0 for r in rates],
                   [100 * (r["ci95_high"] - r["rate"]) if r else 0 for r in rates]]
            ax.bar(x + (i - 1.5) * width, val, width, yerr=np.clip(err, 0, None), capsize=3, label=f"{setting}, {kind}")
            i += 1
    ax.set_xticks(x, BACKBONES)
    ax.set_ylabel("success (%), 10 training objects, 95% CI")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.1))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    train, unseen = load_runs("train"), load_runs("unseen")
    mse_md, mse_summary = mse_section()
    probe_path = HERE / "probe" / "probe.md"
    parts = ["## Table 3: success on the 10 training objects (novice operator, seed 0, 30 throws per object)", "",
             success_table(train) if train else "(not run)", "",
             "## Table 4: success on the 3 unseen objects (same protocol)", "",
             success_table(unseen) if unseen else "(not run)", "",
             "## Table 2: action MSE on the validation split", "", mse_md or "(not run)", "",
             "## What f^g knows: linear probes", "", probe_path.read_text() if probe_path.exists() else "(not run)"]
    (HERE / "tables.md").write_text("\n".join(parts) + "\n")
    summary = {s: {k: m["mean"] for k, m in methods.items()} for s, methods in train.items()}
    (HERE / "results.json").write_text(json.dumps({"train_objects": summary,
                                                    "unseen_objects": {s: {k: m["mean"] for k, m in ms.items()}
                                                                       for s, ms in unseen.items()},
                                                    "mse": mse_summary}, indent=2))
    if train:
        plot(train, HERE / "success_by_setting.png")
    print((HERE / "tables.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
