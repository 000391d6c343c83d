"""Collate session 17's privileged-setting runs (issue 14, PROTOCOL.md) beside session 16's tracked ones into
tables.md, summary.json and
success_by_setting.png (privileged, none, tracked).

    python results/session17_privileged/collate.py             # ShadowHand: tables.md, summary.json, success_by_setting.png
    python results/session17_privileged/collate.py linker16    # linker16 (privileged beside session 16's tracked): *_linker16.*

Reads ``evals/<setting>/<run>_{train,unseen}/`` (telecatch eval-teleop), ``mse/mse.json`` (eval-mse) and ``probe/probe.md``
(probe) under this folder, and session 16's ``evals/`` for the tracked rows. Both sessions' rows of one object set
must share hand, seed, trials, operator and objects (checked): they are the same throws, so each backbone's
privileged and tracked policies are compared paired.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "session16_tracked"))
import collate as s16  # noqa: E402  (session 16's loaders, tables and target test)

# each setting's eval-teleop runs (one label per policy within a setting); the tracked rows are session 16's plus
# this session's tracked ablations
SETTINGS = {"privileged": [HERE / "evals" / "privileged"],
            "tracked": [HERE.parent / "session16_tracked" / "evals", HERE / "evals" / "tracked"],
            "none": [HERE / "evals" / "none"]}
LINKER16 = {"privileged": [HERE / "evals" / "l16_privileged"], "tracked": [HERE.parent / "session16_tracked" / "evals" / "l16"]}
ABLATIONS = ("DP-U3R palm no-recon", "DP-U3R palm Chamfer", "DP-U3R palm seed 1001",
             "DP3 palm seed 1001")   # tracked, PROTOCOL.md additions
MSE_RUNS = {"DP": "/p_dp/", "DP3": "/p_dp3/", "DP-U3R": "/p_dpu3r_world/", "DP-U3R palm": "/p_dpu3r_palm/",
            "DP3 palm": "/p_dp3_palm/"}  # eval-mse rows by their checkpoint folder


def same_throws(settings: dict, objects: str) -> None:
    keys = set()
    for folder in (f for folders in settings.values() for f in folders):
        for path in folder.glob(f"*_{objects}/results.json"):
            c = json.loads(path.read_text())["config"]
            keys.add((c["hand"], c["seed"], c["trials"], c["operator"], tuple(c["objects"])))
    if len(keys) > 1:
        sys.exit(f"{objects}: the two settings' runs are not the same throws: {sorted(keys)}")


def load_setting(folders: list[Path], objects: str) -> tuple[dict, dict]:
    methods, outcomes = {}, {}
    for folder in folders:
        m, o = s16.load(folder, objects)
        methods.update(m)
        outcomes.update(o)
    return methods, outcomes


def setting_lines(loaded: dict) -> list[str]:
    """Per backbone: its success in each setting, and privileged - tracked, tracked - none paired on the same throws."""
    have = [s for s, (methods, _) in loaded.items() if methods]
    lines = ["| backbone | " + " | ".join(have) + " | privileged - tracked (paired) | tracked - none (paired) |",
             "|---" * (len(have) + 3) + "|"]
    for name in s16.POLICIES:
        key = f"policy:{name}"
        cells = [s16.cell(loaded[s][0][key]) if key in loaded[s][0] else "-" for s in have]
        diffs = []
        for a_set, b_set in (("privileged", "tracked"), ("tracked", "none")):  # less object state to the right
            (m_a, o_a), (m_b, o_b) = loaded.get(a_set, ({}, {})), loaded.get(b_set, ({}, {}))
            if key in m_a and key in m_b:
                a, b, p = s16.mcnemar(o_a[key], o_b[key])
                diff = 100 * (m_a[key]["mean"]["rate"] - m_b[key]["mean"]["rate"])
                diffs.append(f"{diff:+.1f} ({a} / {b}, {s16.p_text(p)})")
            else:
                diffs.append("-")
        lines.append(f"| {name} | " + " | ".join(cells + diffs) + " |")
    return lines + [""]


def ablation_lines(methods: dict, outcomes: dict) -> list[str]:
    """The tracked ablations against DP-U3R palm and DP3 palm, paired."""
    lines = []
    pairs = [(name, other) for name in ABLATIONS for other in ("DP-U3R palm", "DP3 palm")]
    for name, other in pairs + [("DP-U3R palm seed 1001", "DP3 palm seed 1001")]:
        x, y = f"policy:{name}", f"policy:{other}"
        if x in outcomes and y in outcomes:
            a, b, p = s16.mcnemar(outcomes[x], outcomes[y])
            diff = 100 * (methods[x]["mean"]["rate"] - methods[y]["mean"]["rate"])
            lines.append(f"- {name} vs {other}: {diff:+.1f} points; caught {a} it dropped, it caught {b} "
                         f"{name} dropped; exact McNemar {s16.p_text(p)}")
    return lines


def mse_section() -> tuple[list[str], dict]:
    path = HERE / "mse" / "mse.json"
    if not path.exists():
        return [], {}
    rep = json.loads(path.read_text())
    order = s16.mse_ordering(rep, MSE_RUNS)
    lines = ["### Table 2 (privileged, held-out episodes 500-599)\n", (HERE / "mse" / "mse.md").read_text(), "",
             "DP > DP3 > DP-U3R (issue 14: >= 8 of 10 objects), per metric:", ""]
    return lines + [f"- {k}: {v['objects_ordered']} of {v['of']}" for k, v in order.items()] + [""], order


def plot(rates: dict, out: Path, hand: str = "ShadowHand") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = s16.PASSIVE + s16.POLICIES + tuple(f"policy:{a}" for a in ABLATIONS)
    names = [n for n in labels if any(n in rates[k] for k in rates)]
    panels = sorted({objects for _, objects in rates}, key=("train", "unseen").index)
    fig, axes = plt.subplots(1, len(panels), figsize=(7 * len(panels), 4.5), squeeze=False)
    for ax, objects in zip(axes[0], panels):
        settings = [s for s, o in rates if o == objects]
        width = 0.8 / len(settings)
        for i, setting in enumerate(settings):
            vals = [rates[(setting, objects)].get(n) for n in names]
            xs = [j + (i - (len(settings) - 1) / 2) * width for j in range(len(names))]
            err = [[100 * (v["rate"] - v["ci95_low"]) if v else 0 for v in vals],
                   [100 * (v["ci95_high"] - v["rate"]) if v else 0 for v in vals]]
            n = next(v["trials"] for v in vals if v)
            ax.bar(xs, [100 * v["rate"] if v else 0 for v in vals], width, yerr=err, capsize=3,
                   label=f"{setting} (n = {n})")
        ax.set_xticks(range(len(names)), [n.removeprefix("policy:") for n in names], rotation=25, ha="right")
        ax.set_ylim(0, 115)
        ax.set_title(f"{hand}, {objects} objects (throws seed 200)")
        ax.set_ylabel("success % (Wilson 95% CI)")
        ax.legend(loc="upper center", ncol=3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def main(tag: str = "") -> None:
    """``tag`` ``linker16``: that hand's privileged runs beside session 16's tracked ones (no Table 2 / probes)."""
    settings = LINKER16 if tag else SETTINGS
    suffix = f"_{tag}" if tag else ""
    parts, summary, rates = [], {"targets": {}, "settings": {}}, {}
    for objects in ("train", "unseen"):
        same_throws(settings, objects)
        loaded = {setting: load_setting(folders, objects) for setting, folders in settings.items()}
        if not loaded["privileged"][0]:
            continue
        for setting in settings:
            methods, outcomes = loaded[setting]
            if not methods:
                continue
            parts += [f"### {setting} setting, {objects} objects\n", s16.success_table(methods)]
            for u3r in ("DP-U3R", "DP-U3R palm"):
                j = s16.judge(methods, outcomes, u3r)
                parts += s16.verdict_lines(u3r, j)
                summary["targets"][f"{setting}:{objects}:{u3r}"] = j
            if setting == "tracked":
                parts += ablation_lines(methods, outcomes)
            parts.append("")
        parts += [f"### the settings side by side, {objects} objects (the same throws)\n", *setting_lines(loaded)]
        for setting, (m, _) in ((s, v) for s, v in loaded.items() if v[0]):
            rates[(setting, objects)] = {label: r["mean"] for label, r in s16.rows_of(m)}
            summary["settings"][f"{setting}:{objects}"] = rates[(setting, objects)]
    mse, order = mse_section() if not tag else ([], {})
    parts += mse
    summary["mse_ordering"] = order
    probe = HERE / "probe" / "probe.md"
    if probe.exists() and not tag:
        parts += ["### Probes (privileged encoders, held-out privileged frames)\n", probe.read_text()]
    (HERE / f"tables{suffix}.md").write_text("\n".join(parts) + "\n")
    (HERE / f"summary{suffix}.json").write_text(json.dumps(summary, indent=2, default=str))
    if rates:
        plot(rates, HERE / f"success_by_setting{suffix}.png", tag or "ShadowHand")
    print("\n".join(parts))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "")
