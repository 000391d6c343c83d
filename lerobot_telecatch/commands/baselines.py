"""``telecatch baselines``: still-hand and fixed-time-grasp success per object, with 95% CIs."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_env_telecatch.config import headless_config
from lerobot_env_telecatch.objects import TRAIN_OBJECTS, get_object

from ..baselines import evaluate_baselines


@dataclass
class BaselinesConfig:
    hand: str = "shadow"
    objects: list[str] = field(default_factory=lambda: list(TRAIN_OBJECTS))
    episodes: int = 50
    seed: int = 0
    launch_mode: str = "throw"
    out: str | None = None   # writes <out>.json and <out>.md


def baseline_table(results: dict, episodes: int) -> str:
    lines = ["| object | still open hand | still cup | fixed-time grasp (close step) |", "|---|---|---|---|"]
    for name, r in results.items():
        lines.append(f"| {name} | {r.still_open.fmt()} | {r.still_cup.fmt()} | {r.fixed_time_grasp.fmt()} "
                     f"({r.close_step}) |")
    return "\n".join(lines)


def run(cfg: BaselinesConfig) -> int:
    catch = headless_config(cfg.launch_mode)
    seeds = [cfg.seed * 100_000 + i for i in range(cfg.episodes)]
    results = {}
    for name in tqdm(cfg.objects, desc="baselines"):
        env = TelecatchEnv(hand=cfg.hand, object=get_object(name), config=catch, render_mode=None)
        results[name] = evaluate_baselines(env, seeds)
    table = baseline_table(results, cfg.episodes)
    print(f"Baselines: hand={cfg.hand}, launch={cfg.launch_mode}, {cfg.episodes} seeded episodes per object\n")
    print(table)
    if cfg.out:
        out = Path(cfg.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        payload = {name: {"still_open": r.still_open.as_dict(), "still_cup": r.still_cup.as_dict(),
                          "fixed_time_grasp": r.fixed_time_grasp.as_dict(), "close_step": r.close_step}
                   for name, r in results.items()}
        out.with_suffix(".json").write_text(json.dumps(payload, indent=2))
        out.with_suffix(".md").write_text(table + "\n")
    return 0
