"""The run's ``report.md`` and its figures: success tables in the paper's layout (with trial counts and
Wilson 95% CIs, the passive baselines beside them, the paper's numbers labelled as such), Table 2, PPO
reward-term curves of the expert, the policies' training losses, a point-cloud figure and the
side-by-side episode videos. ``render_report`` is a pure function of the collected results.
"""
from __future__ import annotations

import json
import platform
import time
from pathlib import Path

from ..core.defaults import default_checkpoint
from ..core.versions import stack_versions
from . import paper_numbers
from .stages import SHIPPED_LABEL

DIFFERENCES_FROM_PAPER = """\
- **Simulator**: MuJoCo 4 on a CPU (the paper: Isaac Gym on a GPU), 60 Hz control, 5 physics substeps.
- **Hands**: ShadowHand from the gymnasium-robotics wheel on a 6-DoF position-controlled base; the 16-DoF
  hand is this project's own parametric `linker16` (no LinkerHand model is available offline), not the
  paper's LinkerHand-L20.
- **Objects**: the paper's 13 categories rebuilt from convex primitives by this project's code (sizes and
  masses chosen to be plausible), not the paper's meshes.
- **Operator**: a seeded synthetic operator (a PPO expert's plan seen through a reaction delay, perception
  noise and the paper's four error types: timing, pose, force, retargeting, plus tremor) plays the human;
  the paper used people with a glove. Its `novice` / `expert` profiles are in `configs/operators/`; their
  plan comes from the Gaussian expert `expert_<hand>`, not from the expert that collected the dataset.
- **Expert**: PPO with a smaller network ([512, 256, 128]) and 128 envs x 16 steps, sized for 2 CPU cores;
  the dataset comes from the hand's default expert (`telecatch list` marks it: the bounded Beta experts
  `expert_shadow_beta` and `expert_linker16_beta`), see `configs/expert/README.md`.
- **Scale**: the dataset size and training steps of this run are in the Setup section; the paper trained
  on 5000 + 1000 episodes per object on a GPU.
"""


def success_table(results: dict, paper: dict[str, dict[str, float]] | None = None) -> str:
    """``eval-teleop``'s table (rows = methods, columns = objects, pooled mean with CI and counts), plus the
    paper's rows (labelled) for the objects it reports."""
    from ..daim.eval_teleop import markdown_table

    lines = markdown_table(results).rstrip("\n").split("\n")
    objects = list(next(iter(results["methods"].values()))["objects"]) if results["methods"] else []
    for label, per_object in (paper or {}).items():
        cells = [f"{per_object[o]:.1f}" if o in per_object else "-" for o in objects]
        shown = [per_object[o] for o in objects if o in per_object]
        mean = f"{sum(shown) / len(shown):.1f} (paper, {len(shown)} objects shown)" if shown else "-"
        lines.append(f"| *paper: {label}* | " + " | ".join(cells) + f" | {mean} |")
    return "\n".join(lines) + "\n"


def gain_line(results: dict, policy_label: str) -> str | None:
    """'Tele-Catch(X) - Tele-Pure = +N points' with both rates, when both were evaluated."""
    methods = results["methods"]
    pure, catch = methods.get("Tele-Pure"), methods.get(f"Tele-Catch({policy_label})")
    if not (pure and catch):
        return None
    gain = 100 * (catch["mean"]["rate"] - pure["mean"]["rate"])
    return (f"Tele-Catch({policy_label}) {100 * catch['mean']['rate']:.1f}% vs Tele-Pure "
            f"{100 * pure['mean']['rate']:.1f}%: **{gain:+.1f} points** "
            f"(n = {catch['mean']['trials']} episodes each, same env seeds).")


def mse_table(report: dict) -> str:
    """``eval-mse``'s tables, then the paper's noise MSE for the same objects (labelled)."""
    from ..policies.eval_mse import markdown_table

    objects = list(next(iter(report["policies"].values()))["per_object"])
    lines = [markdown_table(report), "*Paper* (noise MSE, epsilon prediction, Isaac Gym data):", "",
             "| policy | " + " | ".join(objects) + " |", "|---" * (len(objects) + 1) + "|"]
    for name, per_object in paper_numbers.NOISE_MSE.items():
        cells = [f"{per_object[o]:.3f}" if o in per_object else "-" for o in objects]
        lines.append(f"| *paper: {name}* | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _rel(path: str | Path, base: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)


def render_report(ctx: dict) -> str:
    """``ctx``: {preset, out, created, machine, stage_seconds, hands: {hand: {...stage outputs, loaded
    JSON under 'teleop_results' / 'mse' / 'collection'}}, figures: {...}}. Returns Markdown."""
    base = Path(ctx["out"])
    lines = [f"# Tele-Catch pipeline report: preset `{ctx['preset']}`", "",
             f"Created {ctx['created']} on {ctx['machine']}. Every rate is successes/trials over seeded episodes "
             "with a Wilson 95% CI; every method of a table ran on the same env seeds. Numbers marked *paper* "
             "are copied from the paper's tables for context (a different simulator, objects and operator).", ""]
    if ctx.get("stage_seconds"):
        lines += ["Stage wall times: " + ", ".join(f"{k} {v:.0f} s" for k, v in ctx["stage_seconds"].items()), ""]
    lines += ["## What differs from the paper", "", DIFFERENCES_FROM_PAPER]
    for hand, h in ctx["hands"].items():
        lines += [f"## Hand `{hand}`", ""]
        col = h.get("collection")
        if col:
            tot = col["counts"]["total"]
            lines += ["### Setup", "",
                      f"- Dataset: `{_rel(h['collect']['root'], base)}`: {tot['kept']} episodes "
                      f"({tot['train']} train / {tot['val']} val), {tot['frames']} frames, objects "
                      f"{', '.join(col['objects'])}; Q(tau) kept {tot['kept']} of {tot['attempts']} expert rollouts "
                      f"({tot['dropped']} dropped, {tot['too_far']} too far).",
                      f"- Policies trained with `lerobot-train`: "
                      + ", ".join(f"`{n}` ({ctx['train_steps']} steps, batch {ctx['batch_size']})"
                                  for n in h.get("train", {})), ""]
        if any(SHIPPED_LABEL in m for res in h.get("teleop_results", {}).values() for m in res["methods"]):
            lines += [f"Rows `{SHIPPED_LABEL}` run the DP-U3R shipped with the package "
                      f"(`lerobot_telecatch/checkpoints/{default_checkpoint(hand, 'policy')}`, trained to the recipe "
                      "of its README on a "
                      "larger dataset), not this run's policy: they show what full training gives, the other "
                      "policy rows what this run's own training gives.", ""]
        for key, res in h.get("teleop_results", {}).items():
            operator, split = key.rsplit("_", 1)
            paper = paper_numbers.SUCCESS_BY_OBJECT if split == "seen" and hand == "shadow" else None
            title = {"seen": "Table 1 (success rate, %)", "unseen": "Unseen objects (success rate, %)",
                     "intent": "Intent benchmark (success rate, %; the operator also lifts to a goal)"}[split]
            lines += [f"### {title}: operator `{operator}`", "", success_table(res, paper)]
            for label in (m[len("Tele-Catch("):-1] for m in res["methods"] if m.startswith("Tele-Catch(")):
                line = gain_line(res, label)
                if line:
                    lines += [line, ""]
            if any("agency" in m for m in res["methods"].values()):
                from ..daim.eval_teleop import agency_table

                lines += [f"How much the robot follows the operator (`{operator}`; distances in the "
                          f"{res.get('agency_space', 'action space')}; flight = before the first contact, hold = "
                          "after the first held step):", "", agency_table(res)]
            for kind in ("png", "pareto"):
                png = h["teleop"][key].get(kind)
                if png and Path(png).exists():
                    lines += [f"![{key} {kind}]({_rel(png, base)})", ""]
        if h.get("mse"):
            lines += ["### Table 2: noise-prediction MSE on the validation split", "", mse_table(h["mse"])]
        fig = ctx["figures"].get(hand, {})
        lines += ["### Training curves", ""]
        if fig.get("ppo"):
            lines += [f"PPO expert (shipped checkpoint; the paper's reward terms, Eq. 3): "
                      f"![ppo]({_rel(fig['ppo'], base)})", ""]
        if fig.get("policy"):
            lines += [f"Diffusion policies (`lerobot-train` log): ![losses]({_rel(fig['policy'], base)})", ""]
        if fig.get("cloud"):
            lines += ["### Point clouds", "", f"![clouds]({_rel(fig['cloud'], base)})", ""]
        vids = h.get("videos", {}).get("episodes", [])
        if vids:
            lines += ["### Episodes: Tele-Pure (left) vs Tele-Catch (right), same seed", ""]
            for v in vids:
                outcome = (f"Tele-Pure {'caught' if v['tele_pure_success'] else 'failed'}, "
                           f"Tele-Catch {'caught' if v['tele_catch_success'] else 'failed'}")
                lines += [f"- `{v['object']}` seed {v['seed']} ({outcome}): [video]({_rel(v['video'], base)})",
                          f"  ![{v['object']}]({_rel(v['png'], base)})"]
            lines.append("")
    return "\n".join(lines)


# ---- figures ----------------------------------------------------------------------------------------

def plot_ppo_curves(csv_path: Path, out: Path) -> Path | None:
    from ..expert.curves import read_curves_csv

    if not csv_path.exists():
        return None
    curves = read_curves_csv(csv_path)
    tags = [t for t in curves if t.startswith("reward/")] + ["episode/success_rate", "episode/drop_rate"]
    return _plot_grid({t: curves[t] for t in tags if t in curves}, out, "PPO iteration")


def plot_policy_curves(curves_by_policy: dict[str, Path], out: Path) -> Path | None:
    import csv

    series: dict[str, list] = {}
    for name, path in curves_by_policy.items():
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        for key in ("loss", "loss_noise", "loss_recon"):
            points = [(float(r["step"]), float(r[key])) for r in rows if r.get(key)]
            if points:
                series[f"{name}: {key}"] = points
    return _plot_grid(series, out, "training step") if series else None


def _plot_grid(series: dict[str, list], out: Path, xlabel: str) -> Path | None:
    if not series:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(series)
    cols = min(4, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.4 * rows), squeeze=False)
    for ax, (title, points) in zip(axes.flat, series.items()):
        xs, ys = zip(*points)
        ax.plot(xs, ys, lw=1)
        ax.set_title(title, fontsize=8)
        ax.set_xlabel(xlabel, fontsize=7)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def machine_description() -> str:
    import os

    import torch

    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no GPU"
    v = stack_versions()
    return (f"{platform.machine()} {os.cpu_count()} cores, {gpu}, Python {platform.python_version()}, torch "
            f"{torch.__version__}, mujoco {v['mujoco']}, lerobot {v['lerobot']}")


def load_json(path: str | Path | None):
    return json.loads(Path(path).read_text()) if path and Path(path).exists() else None


def now() -> str:
    return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
