"""``telecatch eval-teleop``: Tele-Pure vs policy-only vs Tele-Catch success tables with the synthetic
operator (paper Tables 1, 3, 4 and the beta sweep), from any LeRobot diffusion-family checkpoint.

Methods evaluated per object x ``trials`` seeded episodes (the same env seeds for every method):
  ``Still hand``           baseline: zero action (base at rest, fingers half-curled);
  ``Fixed-time grasp``     baseline: open hand, closes at a fixed step (picked per object on
                           calibration seeds disjoint from the evaluation seeds);
  ``tele_pure``            the operator drives (its retargeted glove action is executed);
  ``policy:<name>``        the checkpoint alone (mixer ``none``);
  ``<mixer>:<name>``       the checkpoint with the operator's reference mixed in by ``<mixer>``
                           (``daim`` = Tele-Catch; ``switch``, ``forward_diffuse``, ``teleop`` baselines);
  ``daim:<name>:bv=..``    DAIM with swept beta_v / beta_w.
Every method also gets the agency metrics of ``agency.py`` (how far the executed action is from the
operator's reference in flight and in the hold; with ``--intent=lift`` how far from the operator's goal
the episode ends). Outputs in ``out``: ``results.json`` (every rate with counts and Wilson 95% CI, the
agency means), ``results.md`` (the paper's layout: one row per method, one column per object, then the
mean; then the agency table), ``results.png``, ``pareto.png`` (success against ``ref_distance_hold`` and
``intent_error``) and ``episodes.jsonl`` (one line per episode and method).
"""
from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core import episode
from ..core.daim_config import DAIMConfig, parse_mixer_spec
from ..core.keys import AGENT_POS, TELEOP_ACTION, TELEOP_VALID
from ..core.versions import stack_versions
from ..policies.runtime import (LoadedPolicy, LookaheadPlan, load_policy, plan_ahead, policy_step, set_torch_threads,
                                start_episode)
from .agency import episode_agency, summarise
from .intent import get_intent, intent_error

_log = logging.getLogger(__name__)


@dataclass
class EvalTeleopConfig:
    hand: str = "shadow"
    objects: list[str] = field(default_factory=lambda: ["train"])  # names, or "train" / "unseen"
    trials: int = 15
    seed: int = 0                          # env seeds are seed + 1000 * object index + trial
    operator: str = "novice"
    operator_seed: int = 0
    launch_mode: str = "throw"
    # what observation.environment_state tells the policy (lerobot_env_telecatch/object_state.py): None = each
    # policy in the setting it was trained in (its input size says which), so privileged and tracked
    # checkpoints compare on the same seeds in one run; privileged | tracked | none: all, and an error for a
    # policy trained otherwise. Tele-Pure and the baselines do not read it.
    object_state: str | None = None
    episode_length: int | None = None      # None: the env's 50, or the intent's episode_steps (75)
    intent: str | None = None              # "lift": the operator pursues a goal only it knows (intent.py)
    # checkpoints: name -> pretrained path (a LeRobot policy dir: diffusion, dp3 or dp_u3r)
    policies: dict[str, str] = field(default_factory=dict)
    mixers: list[str] = field(default_factory=lambda: ["daim"])
    include_tele_pure: bool = True
    include_policy_only: bool = True
    include_baselines: bool = True         # still hand + fixed-time grasp rows (a table means something
                                           # only if doing nothing fails)
    beta_v_sweep: list[float] = field(default_factory=list)  # e.g. [1, 10, 20] (paper)
    beta_w_sweep: list[float] = field(default_factory=list)  # e.g. [0.05, 0.1, 0.15]
    # actions executed per chunk: 1 = re-plan every tick (the policy and the glove reference are both
    # fresh at every step); None = the checkpoint's (8). With 8, Tele-Catch(DP-U3R) fell from 69 to
    # 31 percent on the novice table (BENCHMARKS.md, session 2).
    n_action_steps: int | None = 1
    # 1 = the live loop's pipelined schedule (``LookaheadPlan``): the chunk planned on tick t's
    # observation drives tick t + 1 (re-planning every tick). 0 = plan and act on the same observation.
    policy_delay_ticks: int = 0
    device: str = "cpu"
    # torch intra-op threads (None: torch's default, one per core). 1 because runs go side by side: two
    # eval-teleop processes at the default on 2 cores ran ~50x slower (~140 s per episode, measured).
    torch_threads: int | None = 1
    out: str = "outputs/eval_teleop"
    plot: bool = True
    progress: bool = True


def resolve_objects(objects: list[str]) -> list[str]:
    from lerobot_env_telecatch.objects import TRAIN_OBJECTS, UNSEEN_OBJECTS

    out: list[str] = []
    for name in objects:
        out += list({"train": TRAIN_OBJECTS, "unseen": UNSEEN_OBJECTS}.get(name, [name]))
    return out


# ---- episodes ----------------------------------------------------------------------------------------

@dataclass
class Method:
    label: str
    policy: str | None              # None = tele_pure (or a baseline)
    daim: DAIMConfig | None = None
    baseline: str | None = None     # "still_hand" | "fixed_time_grasp"


BASELINE_LABELS = {"still_hand": "Still hand", "fixed_time_grasp": "Fixed-time grasp"}


def build_methods(cfg: EvalTeleopConfig) -> list[Method]:
    methods = ([Method(label, None, baseline=key) for key, label in BASELINE_LABELS.items()]
               if cfg.include_baselines else [])
    if cfg.include_tele_pure:
        methods.append(Method("Tele-Pure", None))
    for name in cfg.policies:
        if cfg.include_policy_only:
            methods.append(Method(f"policy:{name}", name, DAIMConfig(mixer="none")))
        for mixer in cfg.mixers:  # a name, or "<name>:<field>=<value>,..." (core.daim_config.parse_mixer_spec)
            label = f"Tele-Catch({name})" if mixer == "daim" else f"{mixer}:{name}"
            methods.append(Method(label, name, parse_mixer_spec(mixer)))
        for bv in cfg.beta_v_sweep:
            methods.append(Method(f"daim:{name}:beta_v={bv:g}", name, DAIMConfig(beta_v=bv)))
        for bw in cfg.beta_w_sweep:
            methods.append(Method(f"daim:{name}:beta_w={bw:g}", name, DAIMConfig(beta_w=bw)))
    return methods


def episode_steps(cfg: EvalTeleopConfig) -> int | None:
    """The episode length: ``episode_length``, else the intent's, else the env's default (None)."""
    if cfg.episode_length is not None:
        return cfg.episode_length
    spec = get_intent(cfg.intent)
    return spec.episode_steps if spec is not None else None


def make_env(cfg: EvalTeleopConfig, obj: str, drives: bool, point_cloud: bool, render: bool = False,
             object_state: str = "privileged"):
    from .operator_env import make_teleop_env

    return make_teleop_env(operator=cfg.operator, operator_seed=cfg.operator_seed, operator_drives=drives,
                           hand=cfg.hand, object=obj, launch_mode=cfg.launch_mode,
                           episode_steps=episode_steps(cfg), point_cloud=point_cloud, intent=cfg.intent,
                           render_mode="rgb_array" if render else None, object_state=object_state)


def policy_object_state(cfg: EvalTeleopConfig, lp: LoadedPolicy | None) -> str:
    """The env setting a method runs in: its policy's (checked against ``cfg.object_state`` when set)."""
    if lp is None:
        return cfg.object_state or "privileged"
    if cfg.object_state is not None and cfg.object_state != lp.object_state:
        raise ValueError(f"object_state={cfg.object_state!r}, but policies.{lp.name} was trained with "
                         f"object_state={lp.object_state!r} (its environment_state input size); leave "
                         "object_state unset to run each policy in its own setting")
    return lp.object_state


def episode_seed(cfg: EvalTeleopConfig, object_index: int, trial: int) -> int:
    return cfg.seed + 1000 * object_index + trial


def baseline_policy(key: str, env):
    """A ``policy(env, obs, step)`` of ``lerobot_telecatch.baselines`` for one object's env."""
    from lerobot_telecatch import baselines

    if key == "still_hand":
        return baselines.still_cup
    if key == "fixed_time_grasp":
        return baselines.fixed_time_grasp(baselines.calibrate_close_step(env.unwrapped))
    raise ValueError(f"unknown baseline {key!r}; expected one of {sorted(BASELINE_LABELS)}")


def driver(env, seed: int, lp: LoadedPolicy | None, baseline=None, delay_ticks: int = 0):
    """The episode loop's ``(act, on_reset)`` for one method: the policy ``lp`` (re-seeded at the reset;
    ``delay_ticks=1``: its actions follow ``LookaheadPlan``), else ``baseline(env, obs, step)``, else the
    zero action, which the env's operator replaces by its reference (``operator_drives``)."""
    if lp is not None:
        if delay_ticks:
            lookahead = LookaheadPlan()
            act = lambda obs, step: lookahead.action(*plan_ahead(lp, obs, 2))  # (this tick's, the next's)
        else:
            act = lambda obs, step: policy_step(lp, obs)
        return act, lambda obs: start_episode(lp, seed)
    if baseline is not None:
        return (lambda obs, step: baseline(env.unwrapped, obs, step)), None
    n_actions = env.unwrapped.n_actions
    return (lambda obs, step: np.zeros(n_actions)), None


class StepTrace:
    """An ``on_step`` hook keeping what the agency metrics need per step: the executed action and the
    reference (env action space), the reference's validity, contact / hold flags, the base height, and the
    DAIM weight of the step's chunk (when a mixer is attached to ``lp``)."""

    def __init__(self, lp: LoadedPolicy | None):
        self.handle = getattr(lp.policy, "_daim_handle", None) if lp is not None else None
        self.executed, self.reference, self.valid, self.contact, self.holding = [], [], [], [], []
        self.base_z: list[float] = []   # base height in the observation each action was taken in (m)
        self.alphas: list[float] = []
        self.goal: float | None = None
        self.adaptive = getattr(self.handle, "adaptive", None)  # adaptive mixer: its arm and judgement go on record

    def __call__(self, obs, action, reward, terminated, truncated, info) -> None:
        ref = np.asarray(obs[TELEOP_ACTION], dtype=np.float64)
        drove = bool(info.get("teleop_drove", False))
        self.executed.append(ref if drove else np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0))
        self.reference.append(ref)
        self.valid.append(bool(np.asarray(obs[TELEOP_VALID]).reshape(-1)[0] > 0.5))
        self.contact.append(bool(info.get("in_contact", False)))
        self.holding.append(bool(info.get("holding", False)))
        self.base_z.append(float(np.asarray(obs[AGENT_POS]).reshape(-1)[2]))
        self.goal = info.get("intent_goal", self.goal)
        if self.handle is not None and self.handle.last_alpha is not None:
            self.alphas.append(float(self.handle.last_alpha[0]))

    def metrics(self, normalize, last_obs: dict, intent_last_steps: int | None) -> dict:
        """Agency of the episode (``agency.episode_agency`` in the space ``normalize`` maps actions to), the
        intent error when the episode had a goal, and the mean DAIM weight."""
        out = episode_agency(normalize(np.array(self.executed)), normalize(np.array(self.reference)), self.valid,
                             self.contact, self.holding)
        if self.goal is not None and intent_last_steps:
            z = self.base_z[1:] + [float(np.asarray(last_obs[AGENT_POS]).reshape(-1)[2])]  # after each step
            out["intent_error"] = intent_error(z, self.goal, intent_last_steps)
        out["mean_alpha"] = float(np.mean(self.alphas)) if self.alphas else None
        if self.adaptive is not None:  # the arm this episode ran, and whether the hook judged it a catch
            out.update(arm=self.adaptive.label, judged_caught=bool((self.adaptive.last_secure or [False])[0]))
        return out


def run_episode(env, seed: int, lp: LoadedPolicy | None, baseline=None, record: bool = False,
                delay_ticks: int = 0, normalize=None) -> dict:
    """One seeded episode (``driver`` says who acts) with its agency metrics (actions mapped by
    ``normalize``, default the identity). ``record``: the rendered frames under ``frames``.
    ``delay_ticks=1``: the policy's actions follow ``LookaheadPlan`` (the live loop's async schedule)."""
    if delay_ticks not in (0, 1):
        raise ValueError(f"delay_ticks must be 0 or 1, got {delay_ticks!r}")
    act, on_reset = driver(env, seed, lp, baseline, delay_ticks)
    trace = StepTrace(lp)
    ep = episode.run_episode(env, seed, act, on_reset=on_reset, on_step=trace, record=record)
    spec = getattr(env, "intent", None)
    out = {"seed": seed, "success": ep.success, "dropped": ep.dropped,
           **trace.metrics(normalize or (lambda x: x), ep.last_obs, spec.last_steps if spec is not None else None)}
    if record:
        out["frames"] = ep.frames
    return out


def agency_space(loaded: dict[str, LoadedPolicy]):
    """The action space the agency metrics are measured in: the first policy's normalised action space (for
    every method, so that rows compare), else the env's [-1, 1] targets. Returns (name, normalize)."""
    import torch

    from .denoise_hook import action_normalizer_from_processor

    for name, lp in loaded.items():
        affine = action_normalizer_from_processor(lp.preprocessor)
        return f"normalised action space of policy {name!r}", (
            lambda x: affine(torch.as_tensor(x, dtype=torch.float32)).double().numpy())
    return "env action space ([-1, 1] targets)", (lambda x: x)


def evaluate(cfg: EvalTeleopConfig) -> dict:
    from lerobot_telecatch.stats import Rate

    from .denoise_hook import attach_daim

    from tqdm import tqdm

    objects = resolve_objects(cfg.objects)
    if cfg.object_state is not None:
        from lerobot_env_telecatch.object_state import check_object_state

        check_object_state(cfg.object_state, "object_state")
    if cfg.policy_delay_ticks not in (0, 1):
        raise ValueError(f"policy_delay_ticks must be 0 or 1, got {cfg.policy_delay_ticks!r}")
    set_torch_threads(cfg.torch_threads)
    n_action_steps = 2 if cfg.policy_delay_ticks else cfg.n_action_steps  # the delayed schedule re-plans every tick
    loaded = {n: load_policy(p, cfg.device, n_action_steps, name=n, field=f"policies.{n}")
              for n, p in cfg.policies.items()}
    space, normalize = agency_space(loaded)
    results: dict = {"config": {k: v for k, v in vars(cfg).items()}, "versions": stack_versions(),
                     "agency_space": space, "methods": {}}
    methods = build_methods(cfg)
    bar = tqdm(total=len(methods) * len(objects) * cfg.trials, desc="eval-teleop", disable=not cfg.progress)
    for method in methods:
        lp = loaded.get(method.policy) if method.policy else None
        if lp is not None:
            attach_daim(lp.policy, method.daim, preprocessor=lp.preprocessor)
        per_obj, episodes = {}, []
        t0 = time.perf_counter()
        bar.set_postfix_str(method.label)
        for oi, obj in enumerate(objects):
            drives = lp is None and method.baseline is None
            env = make_env(cfg, obj, drives=drives, point_cloud=bool(lp and lp.needs_point_cloud),
                           object_state=policy_object_state(cfg, lp))
            baseline = baseline_policy(method.baseline, env) if method.baseline else None
            outcomes = []
            for k in range(cfg.trials):
                outcomes.append({"object": obj, **run_episode(env, episode_seed(cfg, oi, k), lp, baseline,
                                                              delay_ticks=cfg.policy_delay_ticks, normalize=normalize)})
                bar.update()
            env.close()
            per_obj[obj] = Rate(sum(o["success"] for o in outcomes), len(outcomes)).as_dict()
            episodes += outcomes
        total = Rate(sum(r["successes"] for r in per_obj.values()), sum(r["trials"] for r in per_obj.values()))
        results["methods"][method.label] = {"objects": per_obj, "mean": total.as_dict(), "agency": summarise(episodes),
                                            "object_state": policy_object_state(cfg, lp),
                                            "seconds": round(time.perf_counter() - t0, 1)}
        results.setdefault("episodes", {})[method.label] = episodes
        _log.info("%s: %s", method.label, total.fmt())
    bar.close()
    return results


def markdown_table(results: dict) -> str:
    methods = results["methods"]
    if not methods:
        return "(no methods)\n"
    objects = list(next(iter(methods.values()))["objects"])
    head = "| method | " + " | ".join(objects) + " | mean [95% CI] (n) |"
    lines = [head, "|" + "---|" * (len(objects) + 2)]
    for label, m in methods.items():
        cells = [f"{100 * m['objects'][o]['rate']:.1f}" for o in objects]
        mean = m["mean"]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {100 * mean['rate']:.1f} "
                     f"[{100 * mean['ci95_low']:.1f}, {100 * mean['ci95_high']:.1f}] ({mean['successes']}/{mean['trials']}) |")
    return "\n".join(lines) + "\n"


def _fmt(cell: dict, scale: float = 1.0, digits: int = 3) -> str:
    return "-" if not cell["n"] else f"{scale * cell['mean']:.{digits}f} ({cell['n']})"


def agency_table(results: dict) -> str:
    """Success next to the agency means (each with the number of episodes it averages)."""
    methods = results["methods"]
    with_intent = any("intent_error" in m.get("agency", {}) for m in methods.values())
    head = "| method | success [95% CI] | ref_distance_flight | ref_distance_hold |" + (
        " intent_error (mm, successes) |" if with_intent else "")
    lines = [head, "|" + "---|" * (4 + with_intent)]
    for label, m in methods.items():
        a, mean = m["agency"], m["mean"]
        row = (f"| {label} | {100 * mean['rate']:.1f} [{100 * mean['ci95_low']:.1f}, {100 * mean['ci95_high']:.1f}] "
               f"| {_fmt(a['ref_distance_flight'])} | {_fmt(a['ref_distance_hold'])} |")
        if with_intent:
            row += f" {_fmt(a['intent_error'], 1000.0, 1)} |" if "intent_error" in a else " - |"
        lines.append(row)
    return "\n".join(lines) + "\n"


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(results["methods"])
    means = [results["methods"][k]["mean"] for k in labels]
    rate = np.array([100 * m["rate"] for m in means])
    err = np.array([[100 * (m["rate"] - m["ci95_low"]) for m in means], [100 * (m["ci95_high"] - m["rate"]) for m in means]])
    fig, ax = plt.subplots(figsize=(max(4, 1.2 * len(labels)), 3.5))
    ax.bar(range(len(labels)), rate, yerr=err, capsize=4, color="#4a78b5")
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right")
    ax.set_ylabel("success rate (%) with 95% CI")
    ax.set_ylim(0, 100)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(cfg: EvalTeleopConfig) -> int:
    from ..viz.pareto import pareto_plot

    logging.basicConfig(level=logging.INFO)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    results = evaluate(cfg)
    episodes = results.pop("episodes", {})
    with open(out / "episodes.jsonl", "w") as f:
        for label, rows in episodes.items():
            for row in rows:
                f.write(json.dumps({"method": label, **row}, default=str) + "\n")
    (out / "results.json").write_text(json.dumps(results, indent=2, default=str))
    table = markdown_table(results)
    header = (f"# Teleoperation success ({cfg.hand}, operator `{cfg.operator}`, {cfg.trials} trials per object, "
              f"launch `{cfg.launch_mode}`{f', intent `{cfg.intent}`' if cfg.intent else ''})\n\n"
              "Cells: success rate (%). Mean: pooled over objects, Wilson 95% CI.\n\n")
    if cfg.policy_delay_ticks:
        header += ("Policies act one tick late (`policy_delay_ticks=1`: the chunk planned on a tick's observation "
                   "drives the next tick, as in the live loop's async inference).\n\n")
    agency = (f"\n## How much the robot follows the operator\n\nDistances: mean per-step L2 between the executed "
              f"action and the operator's reference, in the {results['agency_space']} (mean over episodes, "
              "their number in brackets); flight = before the first hand contact, hold = after the first step "
              "the object is held. intent_error: mean |base height - goal| over the last steps of successful "
              "episodes.\n\n" + agency_table(results))
    (out / "results.md").write_text(header + table + agency)
    if cfg.plot and results["methods"]:
        plot(results, out / "results.png")
        pareto_plot(results, out / "pareto.png", title=f"{cfg.hand}, operator {cfg.operator}")
    print(table + agency)
    return 0


__all__ = ["EvalTeleopConfig", "evaluate", "run", "run_episode", "markdown_table"]
