"""``telecatch demo``: build the env, roll out episodes on a few objects, write a video, PNGs and a summary.

The policy is the shipped PPO expert for the hand when one is in the repo, else the fixed-time
scripted grasp; the still-cup baseline runs on the same seeds for comparison.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_env_telecatch.objects import get_object

from ..baselines import as_action_source, fixed_time_grasp, still_cup
from ..core.episode import run_episode
from ..core.keys import POINT_CLOUD
from ..stats import Rate
from ..viz.media import side_by_side, write_grid, write_point_cloud_png, write_video


@dataclass
class DemoConfig:
    out: str = "outputs/demo"
    hand: str = "shadow"
    objects: list[str] = field(default_factory=lambda: ["ball", "teapot", "cup", "truck"])
    episodes: int = 3            # per object
    seed: int = 0
    launch_mode: str = "throw"
    video_episodes: int = 1      # per object, recorded side by side: policy | still cup


def _policy(hand: str):
    from ..expert.checkpoint import ExpertPolicy, shipped_expert_dir
    from ..expert.evaluate import expert_as_policy

    folder = shipped_expert_dir(hand)
    if not (folder / "expert.json").exists():
        return "fixed-time grasp (no shipped expert for this hand)", fixed_time_grasp(14)
    return f"PPO expert ({folder.name})", expert_as_policy(ExpertPolicy.load(folder))


def _rollout(env: TelecatchEnv, policy, seed: int, record: bool):
    """(last info, rendered frames or [], the first and the last point cloud) of one seeded episode."""
    ep = run_episode(env, seed, as_action_source(env, policy), record=record)
    return ep.info, ep.frames, ep.first_obs.get(POINT_CLOUD), ep.last_obs.get(POINT_CLOUD)


def run(cfg: DemoConfig) -> int:
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    label, policy = _policy(cfg.hand)
    summary = {"hand": cfg.hand, "launch_mode": cfg.launch_mode, "policy": label, "objects": {}}
    videos, stills, clouds, cloud_titles = [], [], [], []
    bar = tqdm(total=len(cfg.objects) * cfg.episodes, desc="demo")
    for oi, name in enumerate(cfg.objects):
        env = TelecatchEnv(hand=cfg.hand, object=get_object(name), launch_mode=cfg.launch_mode)
        wins = {"policy": 0, "still_cup": 0}
        for ep in range(cfg.episodes):
            seed = cfg.seed * 10_000 + oi * 100 + ep
            record = ep < cfg.video_episodes
            info, frames, cloud0, cloud1 = _rollout(env, policy, seed, record)
            base_info, base_frames, _, _ = _rollout(env, still_cup, seed, record)
            wins["policy"] += int(info["is_success"])
            wins["still_cup"] += int(base_info["is_success"])
            if record:
                videos.append(side_by_side(frames, base_frames))
                stills.append(frames[len(frames) // 3])
                clouds += [cloud0, cloud1]
                cloud_titles += [f"{name}: first frame", f"{name}: last frame"]
            bar.update()
        summary["objects"][name] = {k: Rate(v, cfg.episodes).as_dict() for k, v in wins.items()}
        env.close()
    bar.close()
    write_video(out / "episodes.mp4", [f for v in videos for f in v])
    write_grid(out / "frames.png", stills, columns=min(4, len(stills)))
    write_point_cloud_png(out / "point_clouds.png", clouds[:4], cloud_titles[:4])
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    lines = [f"# telecatch demo: {cfg.hand}, launch `{cfg.launch_mode}`", "",
             f"Policy: {label}. Baseline: still half-curled hand (zero action), same seeds.", "",
             "| object | policy | still cup |", "|---|---|---|"]
    for name, r in summary["objects"].items():
        lines.append(f"| {name} | {Rate(r['policy']['successes'], r['policy']['trials']).fmt()} | "
                     f"{Rate(r['still_cup']['successes'], r['still_cup']['trials']).fmt()} |")
    lines += ["", "Files: `episodes.mp4` (left: policy, right: still cup), `frames.png`, `point_clouds.png`."]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"\nwrote {out}/episodes.mp4, frames.png, point_clouds.png, summary.json, summary.md")
    return 0
