"""Collate session 18's rows (issue 14, PROTOCOL.md) beside sessions 16-17's into tables.md, summary.json,
success_by_training_seed.png and success_by_setting_linker16.png.

    python results/session18_completion/collate.py

Reads ``evals/<part>/<run>_{train,unseen}/`` here (telecatch eval-teleop), ``mse_l16_privileged/mse.json``
(telecatch eval-mse), and the earlier sessions' ``evals/``. Every object set's runs must be the same throws
(hand, seed, trials, operator, objects: checked), so rows are compared paired.
- ShadowHand tracked: each backbone's trainings (seed 1000: session 16; seed 1001: session 17 for the palm
  policies, this session for the others; seed 1002: this session), each pair of trainings compared on the same
  throws, and issue 14's target judged on the pool of the seeds every backbone has (k x 300 throw-outcomes).
- Tele-Catch (`daim`, `novice`) per tracked backbone (seed 1000) beside the policy alone and Tele-Pure.
- linker16: the five policies in the privileged setting (session 17's three and this session's two), session
  16's tracked rows and this session's `none` rows, side by side; Table 2 privileged.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from lerobot_telecatch.stats import wilson_interval

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent
sys.path.insert(0, str(RESULTS / "session16_tracked"))
import collate as s16  # noqa: E402  (session 16's loaders, tables, target test, McNemar)


def _load_s17():
    """Session 17's collate module (its file is also called collate.py, so it is loaded by path)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("collate_s17", RESULTS / "session17_privileged" / "collate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


s17 = _load_s17()
TRACKED_SEEDS = {1000: [RESULTS / "session16_tracked" / "evals"],
                 1001: [RESULTS / "session17_privileged" / "evals" / "tracked", HERE / "evals" / "tracked"],
                 1002: [HERE / "evals" / "tracked"]}   # training seed -> the folders of its tracked rows
TELECATCH = [RESULTS / "session16_tracked" / "evals", RESULTS / "session17_privileged" / "evals" / "tracked",
             HERE / "evals" / "telecatch"]   # Tele-Catch(<policy>) rows and the seed-1000 policies alone
LINKER16 = {"privileged": [RESULTS / "session17_privileged" / "evals" / "l16_privileged", HERE / "evals" / "l16_privileged"],
            "tracked": [RESULTS / "session16_tracked" / "evals" / "l16"],
            "none": [HERE / "evals" / "l16_none"]}
MSE_RUNS = {"DP": "/l16p_dp/", "DP3": "/l16p_dp3/", "DP-U3R": "/l16p_dpu3r_world/", "DP-U3R palm": "/l16p_dpu3r_palm/",
            "DP3 palm": "/l16p_dp3_palm/"}  # eval-mse rows by their checkpoint folder


def seed_rows(objects: str) -> dict:
    """{backbone: {seed: (result, outcomes)}} of the tracked ShadowHand policies; labels past seed 1000 carry " seed <n>"."""
    out = {}
    for seed, folders in TRACKED_SEEDS.items():
        methods, outcomes = s17.load_setting(folders, objects)
        for name in s16.POLICIES:
            key = f"policy:{name}" + ("" if seed == 1000 else f" seed {seed}")
            if key in methods:
                out.setdefault(name, {})[seed] = (methods[key], outcomes[key])
    return out


def pooled(runs: dict) -> dict:
    """The trainings' outcomes as one sample: rate and Wilson 95% interval over the throws x the trainings (it
    counts the throws' spread, and the trainings' only as far as these few trainings show it)."""
    outcomes = {(seed, *throw): ok for seed, (_, o) in runs.items() for throw, ok in o.items()}
    k, n = sum(outcomes.values()), len(outcomes)
    low, high = wilson_interval(k, n)
    return {"rate": k / n, "ci95_low": low, "ci95_high": high, "successes": k, "trials": n, "outcomes": outcomes}


def pct(r: dict) -> str:
    return f"{100 * r['rate']:.1f} [{100 * r['ci95_low']:.1f}, {100 * r['ci95_high']:.1f}] ({r['successes']}/{r['trials']})"


def seed_lines(rows: dict, seeds: tuple) -> tuple[list[str], dict]:
    """One row per backbone: each training's success, the spread, and the pool of ``seeds`` (when all ran);
    then each pair of trainings of a backbone compared on the same throws."""
    lines = ["| backbone | " + " | ".join(f"seed {s}" for s in TRACKED_SEEDS) + " | largest - smallest | pooled |",
             "|---" * (len(TRACKED_SEEDS) + 3) + "|"]
    pools, pairs = {}, []
    for name in s16.POLICIES:
        runs = rows.get(name, {})
        rates = [100 * runs[s][0]["mean"]["rate"] for s in runs]
        if all(s in runs for s in seeds):
            pools[name] = pooled({s: runs[s] for s in seeds})
        lines.append(f"| {name} | " + " | ".join(s16.cell(runs[s][0]) if s in runs else "-" for s in TRACKED_SEEDS)
                     + f" | {max(rates) - min(rates):.1f} | " + (pct(pools[name]) if name in pools else "-") + " |")
        done = sorted(runs)
        for i, a_seed in enumerate(done):
            for b_seed in done[i + 1:]:
                a, b, p = s16.mcnemar(runs[b_seed][1], runs[a_seed][1])
                diff = 100 * (runs[b_seed][0]["mean"]["rate"] - runs[a_seed][0]["mean"]["rate"])
                pairs.append(f"- {name}, seed {b_seed} vs {a_seed}: {diff:+.1f} points ({a} / {b} discordant throws, "
                             f"exact McNemar {s16.p_text(p)})")
    return lines + [""] + pairs + [""], pools


def complete_seeds(rows: dict) -> tuple:
    """The training seeds every backbone has rows for."""
    return tuple(s for s in TRACKED_SEEDS if all(s in rows.get(n, {}) for n in s16.POLICIES))


def judge_pooled(pools: dict, u3r: str) -> dict:
    """Issue 14's success target (session 16's ``judge``) on the pooled trainings, plus the paired test with DP3
    palm; pairs are (training seed, throw): each training with the same seed's training of the other backbone."""
    methods = {f"policy:{n}": {"mean": p} for n, p in pools.items()}
    outcomes = {f"policy:{n}": p["outcomes"] for n, p in pools.items()}
    out = s16.judge(methods, outcomes, u3r)
    if out and "DP3 palm" in pools:
        out["paired_DP3 palm"] = s16.mcnemar(outcomes[f"policy:{u3r}"], outcomes["policy:DP3 palm"])
    return out


def tracked_section() -> tuple[list[str], dict]:
    parts, summary = [], {}
    for objects in ("train", "unseen"):
        rows = seed_rows(objects)
        if not rows:
            continue
        seeds = complete_seeds(rows)
        lines, pools = seed_lines(rows, seeds)
        base, _ = s17.load_setting(TRACKED_SEEDS[1000], objects)
        passive = "; ".join(f"{label} {s16.cell(base[label])}" for label in s16.PASSIVE if label in base)
        parts += [f"### ShadowHand tracked, every training of each backbone, {objects} objects (throws seed 200; "
                  f"pooled: seeds {', '.join(map(str, seeds))}, {len(seeds)} x the throws)\n",
                  f"On these throws: {passive}.\n", *lines]
        for u3r in ("DP-U3R", "DP-U3R palm"):
            j = judge_pooled(pools, u3r)
            parts += [line.replace("%, vs DP", "% (pooled trainings), vs DP", 1) for line in s16.verdict_lines(u3r, j)]
            summary[f"tracked:{objects}:{u3r}:pooled"] = j
            for seed in (s for s in seeds if s != 1000):   # each later training alone (seed 1000: session 16's)
                methods = {f"policy:{n}": rows[n][seed][0] for n in rows}
                outcomes = {f"policy:{n}": rows[n][seed][1] for n in rows}
                j1 = s16.judge(methods, outcomes, u3r)
                parts.append(f"  - seed {seed} alone: {100 * j1['rate']:.1f}%, vs DP {j1['vs_dp_points']:+.1f}, "
                             f"vs DP3 {j1['vs_dp3_points']:+.1f}: target {'met' if j1['met'] else 'MISSED'}")
                summary[f"tracked:{objects}:{u3r}:seed {seed}"] = j1
        parts.append("")
        summary[f"tracked:{objects}:seeds_pooled"] = list(seeds)
        summary[f"tracked:{objects}:pools"] = {n: {k: v for k, v in p.items() if k != "outcomes"} for n, p in pools.items()}
    return parts, summary


def telecatch_section() -> tuple[list[str], dict]:
    """Tele-Catch (daim, novice) per backbone beside each policy alone and Tele-Pure, the same throws."""
    methods, outcomes = s17.load_setting(TELECATCH, "train")
    names = [n for n in s16.POLICIES + ("DP-U3R palm Chamfer",) if f"Tele-Catch({n})" in methods]
    if not names:
        return [], {}
    lines = ["### Tele-Catch per backbone, ShadowHand tracked, training objects (`daim`, `novice`; seed-1000 policies)\n",
             "| backbone | alone | Tele-Catch | Tele-Catch - alone (paired) | Tele-Catch - Tele-Pure (paired) |",
             "|---|---|---|---|---|"]
    summary = {}
    for name in names:
        tc, alone = f"Tele-Catch({name})", f"policy:{name}"
        cells = [s16.cell(methods[alone]) if alone in methods else "-", s16.cell(methods[tc])]
        for other in (alone, "Tele-Pure"):
            if other in outcomes:
                a, b, p = s16.mcnemar(outcomes[tc], outcomes[other])
                diff = 100 * (methods[tc]["mean"]["rate"] - methods[other]["mean"]["rate"])
                cells.append(f"{diff:+.1f} ({a} / {b}, {s16.p_text(p)})")
            else:
                cells.append("-")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
        summary[name] = methods[tc]["mean"]
    return lines + [""], summary


def linker16_section() -> tuple[list[str], dict, dict]:
    parts, summary, rates = [], {}, {}
    for objects in ("train", "unseen"):
        s17.same_throws(LINKER16, objects)
        loaded = {setting: s17.load_setting(folders, objects) for setting, folders in LINKER16.items()}
        for setting, (methods, outcomes) in loaded.items():
            if not methods:
                continue
            parts += [f"### linker16, {setting} setting, {objects} objects\n", s16.success_table(methods)]
            for u3r in ("DP-U3R", "DP-U3R palm"):
                j = s16.judge(methods, outcomes, u3r)
                parts += s16.verdict_lines(u3r, j)
                summary[f"linker16:{setting}:{objects}:{u3r}"] = j
            parts.append("")
            rates[(setting, objects)] = {label: r["mean"] for label, r in s16.rows_of(methods)}
        parts += [f"### linker16, the settings side by side, {objects} objects (the same throws)\n",
                  *s17.setting_lines(loaded)]
    return parts, summary, rates


def mse_section() -> tuple[list[str], dict]:
    path = HERE / "mse_l16_privileged" / "mse.json"
    if not path.exists():
        return [], {}
    order = s16.mse_ordering(json.loads(path.read_text()), MSE_RUNS)
    lines = ["### Table 2, linker16 privileged (held-out episodes 500-599)\n",
             (path.parent / "mse.md").read_text(), "", "DP > DP3 > DP-U3R (issue 14: >= 8 of 10 objects), per metric:", ""]
    return lines + [f"- {k}: {v['objects_ordered']} of {v['of']}" for k, v in order.items()] + [""], order


def seed_rates() -> dict:
    """{(f"seed <n>", objects): {backbone: mean}}: the tracked rows by training, in the shape of
    session 17's ``plot`` (one bar group per training instead of per setting)."""
    rates = {}
    for objects in ("train", "unseen"):
        for name, runs in seed_rows(objects).items():
            for seed, (result, _) in runs.items():
                rates.setdefault((f"seed {seed}", objects), {})[name] = result["mean"]
    return rates


def main() -> None:
    tracked, summary = tracked_section()
    telecatch, tc_summary = telecatch_section()
    l16, l16_summary, rates = linker16_section()
    mse, order = mse_section()
    summary.update(l16_summary, telecatch_tracked_train=tc_summary, mse_ordering_linker16_privileged=order)
    parts = tracked + telecatch + l16 + mse
    (HERE / "tables.md").write_text("\n".join(parts) + "\n")
    (HERE / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    s17.plot(seed_rates(), HERE / "success_by_training_seed.png", "ShadowHand tracked")
    if rates:
        s17.plot(rates, HERE / "success_by_setting_linker16.png", "linker16")
    print("\n".join(parts))


if __name__ == "__main__":
    main()
