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
Outputs in ``out``: ``results.json`` (every rate with counts and Wilson 95% CI), ``results.md``
(the paper's layout: one row per method, one column per object, then the mean), ``results.png``.
"""
from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .schedule import DAIMConfig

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
    episode_length: int = 50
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
    # fresh at every step); None = the checkpoint's (8). With 8, Tele-Catch(DP-U3R) fell from 69% to
    # 31% on the novice table (BENCHMARKS.md, session 2).
    n_action_steps: int | None = 1
    # 1 = the live loop's pipelined schedule (``LookaheadPlan``): the chunk planned on tick t's
    # observation drives tick t + 1 (re-planning every tick). 0 = plan and act on the same observation.
    policy_delay_ticks: int = 0
    device: str = "cpu"
    out: str = "outputs/eval_teleop"
    plot: bool = True
    progress: bool = True


def resolve_objects(objects: list[str]) -> list[str]:
    from lerobot_env_telecatch.objects import TRAIN_OBJECTS, UNSEEN_OBJECTS

    out: list[str] = []
    for name in objects:
        out += list({"train": TRAIN_OBJECTS, "unseen": UNSEEN_OBJECTS}.get(name, [name]))
    return out


# ---- policies --------------------------------------------------------------------------------------

@dataclass
class LoadedPolicy:
    name: str
    policy: object
    preprocessor: object
    postprocessor: object
    needs_point_cloud: bool


def load_policy(name: str, path: str, device: str = "cpu", n_action_steps: int | None = None) -> LoadedPolicy:
    import lerobot_telecatch.plugins  # noqa: F401  (registers dp3 / dp_u3r)
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    cfg = PreTrainedConfig.from_pretrained(path)
    cfg.device = device
    if n_action_steps is not None:
        cfg.n_action_steps = n_action_steps
    policy = get_policy_class(cfg.type).from_pretrained(path, config=cfg)
    policy.eval()
    pre, post = make_pre_post_processors(cfg, pretrained_path=path,
                                         preprocessor_overrides={"device_processor": {"device": device}})
    return LoadedPolicy(name, policy, pre, post, "observation.point_cloud" in cfg.input_features)


def _policy_batch(lp: LoadedPolicy, obs: dict) -> dict:
    from lerobot.envs.utils import preprocess_observation

    return lp.preprocessor(preprocess_observation({k: np.asarray(v)[None] for k, v in obs.items()}))


def policy_step(lp: LoadedPolicy, obs: dict) -> np.ndarray:
    """One env observation (unbatched) -> one env action, through LeRobot's processors."""
    import torch

    with torch.no_grad():
        action = lp.policy.select_action(_policy_batch(lp, obs))
    action = lp.postprocessor(action)
    return np.asarray(action.detach().cpu().numpy()[0], dtype=np.float64)


def plan_ahead(lp: LoadedPolicy, obs: dict, n: int) -> np.ndarray:
    """Plan a fresh chunk on ``obs`` and return its first ``n`` actions (for this tick and the n - 1 after
    it), in env units: (n, A).

    The policy must keep >= n actions per chunk (``n_action_steps >= n``); the rest of the chunk is
    dropped, so every call re-plans. This is what a pipelined controller needs: the chunk planned on
    the observation of tick t is executed from tick t + 1, at its own time index (see ``LookaheadPlan``).
    """
    import torch

    from lerobot.utils.constants import ACTION

    if lp.policy.config.n_action_steps < n:
        raise ValueError(f"plan_ahead(n={n}) needs n_action_steps >= {n}, the policy keeps "
                         f"{lp.policy.config.n_action_steps}: load it with n_action_steps={n}")
    queue = lp.policy._queues[ACTION]
    queue.clear()  # re-plan on this observation whatever is left of the last chunk
    with torch.no_grad():
        first = lp.policy.select_action(_policy_batch(lp, obs))  # (1, A) normalised
        rest = [queue.popleft() for _ in range(n - 1)]           # (1, A) each: ticks t + 1 ...
    queue.clear()
    actions = lp.postprocessor(torch.cat([first, *rest]))        # (n, A) env units
    return np.asarray(actions.detach().cpu().numpy(), dtype=np.float64)


class LookaheadPlan:
    """The action schedule of a controller whose inference runs one tick behind the simulation.

    At tick t the plan on obs_t is computed *while* the sim executes tick t's action, so that action
    comes from the plan on obs_{t-1}, taken at its index for tick t (the chunk's second action): the
    observation-to-action delay is one control period and the action is the one planned for that time.
    Tick 0 has no earlier plan; it executes the first action of the plan on obs_0, made before the clock
    starts. ``eval-teleop --policy_delay_ticks=1`` runs this schedule synchronously (reproducible tables);
    ``telecatch teleop --async_inference`` runs it with the policy in another process (real time). Both
    call the policy on obs_0, obs_1, ... in the same order, so with the same seeds they give the same actions.
    """

    def __init__(self):
        self.upcoming: np.ndarray | None = None

    def reset(self) -> None:
        self.upcoming = None

    def action(self, planned_now: np.ndarray, planned_next: np.ndarray) -> np.ndarray:
        """Given the plan on this tick's observation, the action to execute at this tick."""
        act = planned_now if self.upcoming is None else self.upcoming
        self.upcoming = planned_next
        return act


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
        for mixer in cfg.mixers:
            label = f"Tele-Catch({name})" if mixer == "daim" else f"{mixer}:{name}"
            methods.append(Method(label, name, DAIMConfig(mixer=mixer)))
        for bv in cfg.beta_v_sweep:
            methods.append(Method(f"daim:{name}:beta_v={bv:g}", name, DAIMConfig(beta_v=bv)))
        for bw in cfg.beta_w_sweep:
            methods.append(Method(f"daim:{name}:beta_w={bw:g}", name, DAIMConfig(beta_w=bw)))
    return methods


def make_env(cfg: EvalTeleopConfig, obj: str, drives: bool, point_cloud: bool, render: bool = False):
    from lerobot_env_telecatch.operator_wrapper import make_teleop_env

    return make_teleop_env(operator=cfg.operator, operator_seed=cfg.operator_seed, operator_drives=drives,
                           hand=cfg.hand, object=obj, launch_mode=cfg.launch_mode,
                           episode_steps=cfg.episode_length, point_cloud=point_cloud,
                           render_mode="rgb_array" if render else None)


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


def run_episode(env, seed: int, lp: LoadedPolicy | None, baseline=None, record: bool = False,
                delay_ticks: int = 0) -> dict:
    """One seeded episode. Driver: ``lp`` (policy, with whatever mixer is attached), else ``baseline``
    (``policy(env, obs, step)``), else the env's operator (``operator_drives``; the zero action is
    replaced by the operator's reference). ``record``: the rendered frames under ``frames``.
    ``delay_ticks=1``: the policy's actions follow ``LookaheadPlan`` (the live loop's async schedule)."""
    import torch

    if delay_ticks not in (0, 1):
        raise ValueError(f"delay_ticks must be 0 or 1, got {delay_ticks!r}")
    obs, _ = env.reset(seed=seed)
    if lp is not None:
        lp.policy.reset()
        torch.manual_seed(seed)  # the diffusion prior noise: the same episode gives the same actions in any run
    lookahead = LookaheadPlan() if delay_ticks else None
    alphas, info, done, step = [], {}, False, 0
    frames = [env.render()] if record else []
    while not done:
        if lp is not None and lookahead is not None:
            action = lookahead.action(*plan_ahead(lp, obs, 2))  # (this tick's, the next's)
        elif lp is not None:
            action = policy_step(lp, obs)
        elif baseline is not None:
            action = baseline(env.unwrapped, obs, step)
        else:
            action = np.zeros(env.unwrapped.n_actions)
        obs, _, terminated, truncated, info = env.step(action)
        step += 1
        handle = getattr(lp.policy, "_daim_handle", None) if lp is not None else None
        if handle is not None and handle.last_alpha is not None:
            alphas.append(float(handle.last_alpha[0]))
        if record:
            frames.append(env.render())
        done = terminated or truncated
    out = {"success": bool(info.get("is_success", False)), "dropped": bool(info.get("dropped", False)),
           "mean_alpha": float(np.mean(alphas)) if alphas else None}
    if record:
        out["frames"] = frames
    return out


def evaluate(cfg: EvalTeleopConfig) -> dict:
    from lerobot_telecatch.stats import Rate

    from .denoise_hook import attach_daim

    from tqdm import tqdm

    objects = resolve_objects(cfg.objects)
    if cfg.policy_delay_ticks not in (0, 1):
        raise ValueError(f"policy_delay_ticks must be 0 or 1, got {cfg.policy_delay_ticks!r}")
    n_action_steps = 2 if cfg.policy_delay_ticks else cfg.n_action_steps  # the delayed schedule re-plans every tick
    loaded = {n: load_policy(n, p, cfg.device, n_action_steps) for n, p in cfg.policies.items()}
    results: dict = {"config": {k: v for k, v in vars(cfg).items()}, "methods": {}}
    methods = build_methods(cfg)
    bar = tqdm(total=len(methods) * len(objects) * cfg.trials, desc="eval-teleop", disable=not cfg.progress)
    for method in methods:
        lp = loaded.get(method.policy) if method.policy else None
        if lp is not None:
            attach_daim(lp.policy, method.daim, preprocessor=lp.preprocessor)
        per_obj = {}
        t0 = time.perf_counter()
        bar.set_postfix_str(method.label)
        for oi, obj in enumerate(objects):
            drives = lp is None and method.baseline is None
            env = make_env(cfg, obj, drives=drives, point_cloud=bool(lp and lp.needs_point_cloud))
            baseline = baseline_policy(method.baseline, env) if method.baseline else None
            outcomes = []
            for k in range(cfg.trials):
                outcomes.append(run_episode(env, episode_seed(cfg, oi, k), lp, baseline,
                                            delay_ticks=cfg.policy_delay_ticks))
                bar.update()
            env.close()
            wins = sum(o["success"] for o in outcomes)
            per_obj[obj] = Rate(wins, len(outcomes)).as_dict()
        total = Rate(sum(r["successes"] for r in per_obj.values()), sum(r["trials"] for r in per_obj.values()))
        results["methods"][method.label] = {"objects": per_obj, "mean": total.as_dict(),
                                            "seconds": round(time.perf_counter() - t0, 1)}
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
    logging.basicConfig(level=logging.INFO)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    results = evaluate(cfg)
    (out / "results.json").write_text(json.dumps(results, indent=2, default=str))
    table = markdown_table(results)
    header = (f"# Teleoperation success ({cfg.hand}, operator `{cfg.operator}`, {cfg.trials} trials per object, "
              f"launch `{cfg.launch_mode}`)\n\nCells: success rate (%). Mean: pooled over objects, Wilson 95% CI.\n\n")
    if cfg.policy_delay_ticks:
        header += ("Policies act one tick late (`policy_delay_ticks=1`: the chunk planned on a tick's observation "
                   "drives the next tick, as in the live loop's async inference).\n\n")
    (out / "results.md").write_text(header + table)
    if cfg.plot and results["methods"]:
        plot(results, out / "results.png")
    print(table)
    return 0


__all__ = ["EvalTeleopConfig", "evaluate", "run", "load_policy", "policy_step", "markdown_table"]
