"""``telecatch eval-expert``: per-object success of an expert over N seeded episodes, with 95% CIs."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_env_telecatch.config import CatchConfig, headless_config
from lerobot_env_telecatch.objects import get_object

from ..core.episode import run_episode
from ..stats import Rate
from .checkpoint import ExpertPolicy, shipped_expert_dir
from .observations import privileged_observation

EVAL_SEED_OFFSET = 10_000_000  # evaluation seeds never overlap the training envs' seeds


def episode_seed(seed: int, object_index: int, episode: int) -> int:
    return EVAL_SEED_OFFSET + seed * 100_000 + object_index * 1_000 + episode


def expert_slot(expert: ExpertPolicy, object_name: str) -> int:
    """The object's one-hot slot in the expert's observation (-1: an object it was not trained on)."""
    trained = list(expert.meta.objects)
    return trained.index(object_name) if object_name in trained else -1


class ExpertActor:
    """The expert as the episode loop's action source ``act(obs, step)`` for one env and one episode: its
    observation is privileged sim state plus its previous action (zero before the first step)."""

    def __init__(self, expert: ExpertPolicy, env: TelecatchEnv, slot: int, n_objects: int):
        self.expert, self.env, self.slot, self.n_objects = expert, env, slot, n_objects
        self.prev = np.zeros(env.n_actions)

    def __call__(self, obs: dict, step: int) -> np.ndarray:
        self.prev = self.expert.act(privileged_observation(self.env, self.prev, self.slot, self.n_objects))
        return self.prev


def expert_as_policy(expert: ExpertPolicy):
    """The expert as a ``policy(env, obs, step) -> action`` (the baselines' interface); a fresh
    ``ExpertActor`` at each episode's step 0 (one episode at a time)."""
    n_objects = len(expert.meta.objects)
    current: list[ExpertActor] = []

    def policy(env: TelecatchEnv, obs: dict, step: int) -> np.ndarray:
        if step == 0 or not current:
            current[:] = [ExpertActor(expert, env, expert_slot(expert, env.idx.obj.name), n_objects)]
        return current[0](obs, step)

    return policy


def run_expert_episode(env: TelecatchEnv, expert: ExpertPolicy, slot: int, n_objects: int, seed: int,
                       on_step=None) -> dict:
    """One deterministic episode; ``on_step(obs, action, reward, terminated, truncated, info)`` sees every
    step (``obs``: the observation the action was taken in). Returns the last step's info."""
    return run_episode(env, seed, ExpertActor(expert, env, slot, n_objects), on_step=on_step).info


def evaluate_expert(expert: ExpertPolicy, objects: list[str], episodes: int, seed: int = 0,
                    catch: CatchConfig | None = None, progress: bool = True) -> dict[str, Rate]:
    torch.set_num_threads(1)
    catch = catch or headless_config()
    n_objects = len(expert.meta.objects)
    rates = {}
    bar = tqdm(total=episodes * len(objects), desc="eval-expert", disable=not progress)
    for oi, name in enumerate(objects):
        env = TelecatchEnv(hand=expert.meta.hand, object=get_object(name), config=catch, point_cloud=False,
                           render_mode=None)
        slot = expert_slot(expert, name)
        wins = 0
        for ep in range(episodes):
            info = run_expert_episode(env, expert, slot, n_objects, episode_seed(seed, oi, ep))
            wins += int(info["is_success"])
            bar.update()
        rates[name] = Rate(wins, episodes)
        env.close()
    bar.close()
    return rates


def rates_table(rates: dict[str, Rate], title: str) -> str:
    lines = [f"### {title}", "", "| object | success (95% CI) (successes/trials) |", "|---|---|"]
    lines += [f"| {name} | {r.fmt()} |" for name, r in rates.items()]
    total = Rate(sum(r.successes for r in rates.values()), sum(r.trials for r in rates.values()))
    lines.append(f"| **all** | {total.fmt()} |")
    return "\n".join(lines)


@dataclass
class EvalExpertConfig:
    checkpoint: str | None = None       # folder with expert.json + expert.safetensors; default: shipped
    hand: str = "shadow"
    objects: list[str] = field(default_factory=list)  # default: the objects the expert was trained on
    episodes: int = 100
    seed: int = 0
    launch_mode: str = "throw"
    out: str | None = None              # write <out>.json and <out>.md


def run(cfg: EvalExpertConfig) -> int:
    expert = ExpertPolicy.load(cfg.checkpoint or shipped_expert_dir(cfg.hand))
    objects = cfg.objects or list(expert.meta.objects)
    catch = headless_config(cfg.launch_mode)
    rates = evaluate_expert(expert, objects, cfg.episodes, cfg.seed, catch)
    table = rates_table(rates, f"Expert {expert.meta.hand}, launch={cfg.launch_mode}, seed={cfg.seed}")
    print(table)
    if cfg.out:
        out = Path(cfg.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.with_suffix(".json").write_text(json.dumps({k: r.as_dict() for k, r in rates.items()}, indent=2))
        out.with_suffix(".md").write_text(table + "\n")
    return 0
