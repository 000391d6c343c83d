"""Collector throughput: frames/s of ``telecatch collect`` with 1300-point clouds, one worker on one core.

    .venv/bin/python bench/bench_collect.py [--checkpoint DIR] [--episodes_per_object 25] [--json PATH]
    .venv/bin/python bench/bench_collect.py --objects ball --episodes_per_object 2 --episode_steps 20   # smoke test

1. End to end: ``telecatch collect`` (workers=1, pinned to one CPU core, torch 1 thread) over 2 objects,
   50-step episodes, ``keep_all`` so every simulated frame is written (the filter changes how many frames
   are kept, not what a frame costs): rollouts + journal + shard writing + LeRobot merge, wall clock.
   The collector times its own stages (rollout, journal, LeRobot shard writer, merge); CPU time is reported
   next to wall time because on a shared machine the wall clock also counts other processes' turns.
2. How a rollout frame splits between physics, the depth-camera cloud and the expert's forward, from a
   separate loop on one object on the same core.

The expert defaults to a copy of the checkpoint the PPO run exports (``runs/expert_shadow/expert``), then
the shipped one; weights do not change the cost of a frame (only how the episode unfolds).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import BenchRun, Figure, add_json_option

REPO_ROOT = Path(__file__).resolve().parent.parent


def pick_checkpoint(arg: str | None, tmp: Path) -> Path:
    from lerobot_telecatch.expert.checkpoint import shipped_expert_dir

    for cand in ([Path(arg)] if arg else []) + [REPO_ROOT / "runs/expert_shadow/expert", shipped_expert_dir("shadow")]:
        if (cand / "expert.json").exists() and (cand / "expert.safetensors").exists():
            dst = tmp / "expert"
            shutil.copytree(cand, dst)  # a snapshot: the training run rewrites its export
            return dst
    raise SystemExit("no expert checkpoint found; pass --checkpoint")


def figures(result: dict) -> list[Figure]:
    return [Figure("collect_frames_per_s", "collector frames/s with clouds, one core, end to end (wall clock)",
                   result["frames_per_s_end_to_end"], "frames/s", ">= 300"),
            Figure("collect_frames_per_cpu_s", "the same per CPU-second of the collector (dedicated-core estimate)",
                   result["frames_per_cpu_s_end_to_end"], "frames/s", ">= 300"),
            Figure("collect_rollout_stage_frames_per_s", "collector's rollout stage alone (env + cloud + expert)",
                   result["frames_per_s_rollout_stage"], "frames/s"),
            Figure("collect_q_tau_pass_rate", "Q(tau) pass rate of this expert's rollouts",
                   100 * result["q_tau_pass_rate_of_this_expert"], "%")]


def breakdown(cfg, checkpoint: Path, n_frames: int) -> dict:
    """Seconds per frame of each stage, on one object."""
    import torch

    from lerobot_env_telecatch.objects import get_object
    from lerobot_telecatch.expert.checkpoint import ExpertPolicy
    from lerobot_telecatch.expert.collect import catch_config, make_env
    from lerobot_telecatch.expert.observations import privileged_observation
    from lerobot_env_telecatch.catch_env import TelecatchEnv

    torch.set_num_threads(1)
    expert = ExpertPolicy.load(checkpoint)
    obj = cfg.objects[0]
    slot = list(expert.meta.objects).index(obj) if obj in expert.meta.objects else -1
    env_cloud = make_env(cfg, obj)
    nocloud_cfg = catch_config(cfg, obj)
    nocloud_cfg.point_cloud = False
    env_plain = TelecatchEnv(hand=cfg.hand, object=get_object(obj), config=nocloud_cfg, point_cloud=False,
                             render_mode=None)
    out = {}
    for name, env in (("env_step_with_cloud", env_cloud), ("env_step_no_cloud", env_plain)):
        rng = np.random.default_rng(0)
        n, t_env, t_exp = 0, 0.0, 0.0
        env.reset(seed=0)
        prev = np.zeros(env.n_actions)
        while n < n_frames:
            t0 = time.perf_counter()
            a = expert.act(privileged_observation(env, prev, slot, len(expert.meta.objects)))
            t1 = time.perf_counter()
            _, _, term, trunc, _ = env.step(a)
            t2 = time.perf_counter()
            t_exp += t1 - t0
            t_env += t2 - t1
            prev = a
            n += 1
            if term or trunc:
                env.reset(seed=int(rng.integers(1 << 30)))
                prev = np.zeros(env.n_actions)
        out[name] = t_env / n
        out.setdefault("expert_forward", t_exp / n)
    out["point_cloud_only"] = out["env_step_with_cloud"] - out["env_step_no_cloud"]
    env_cloud.close()
    env_plain.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--objects", nargs="+", default=["ball", "teapot"])
    ap.add_argument("--episodes_per_object", type=int, default=25)
    ap.add_argument("--episode_steps", type=int, default=50)
    ap.add_argument("--core", type=int, default=None, help="CPU core to pin to (default: the last one)")
    add_json_option(ap, default="outputs/bench/collect.json", alias="--out")
    args = ap.parse_args()
    bench_run = BenchRun()

    core = args.core if args.core is not None else (os.cpu_count() or 1) - 1
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {core})
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import torch

    torch.set_num_threads(1)
    from lerobot_telecatch.expert.collect import CollectConfig, run
    import lerobot.datasets.aggregate  # noqa: F401  (imports are not collection time)
    import lerobot.datasets.lerobot_dataset  # noqa: F401

    tmp = Path(tempfile.mkdtemp(prefix="bench_collect_"))
    try:
        checkpoint = pick_checkpoint(args.checkpoint, tmp)
        cfg = CollectConfig(root=str(tmp / "ds"), repo_id="bench/telecatch", checkpoint=str(checkpoint),
                            objects=list(args.objects), episodes_per_object=args.episodes_per_object,
                            episode_steps=args.episode_steps, keep_all=True, workers=1,
                            shard_episodes=args.episodes_per_object, progress=False)
        t0, c0 = time.perf_counter(), time.process_time()
        run(cfg)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        info = json.loads((tmp / "ds" / "meta" / "info.json").read_text())
        col = json.loads((tmp / "ds" / "meta" / "telecatch_collection.json").read_text())
        frames = info["total_frames"]
        tot = col["counts"]["total"]
        parts = breakdown(cfg, checkpoint, n_frames=min(frames, 600))
        result = {
            "frames": frames, "episodes": info["total_episodes"], "wall_s": round(wall, 2),
            "cpu_s": round(cpu, 2),
            "frames_per_s_end_to_end": round(frames / wall, 1),
            # on a shared machine the wall clock includes time the core spent on other processes
            "frames_per_cpu_s_end_to_end": round(frames / cpu, 1),
            "stage_share": {k.removesuffix("_s"): round(v / sum(col["timing_s"].values()), 3)
                            for k, v in col["timing_s"].items()},
            # the collector's own rollout stage (env + cloud + expert + recording), wall clock
            "frames_per_s_rollout_stage": round(frames / col["timing_s"]["rollout_s"], 1),
            # a separate loop on one object: how a rollout frame splits between physics, cloud and expert
            "rollout_breakdown_ms_per_frame": {k: round(v * 1e3, 3) for k, v in parts.items()},
            "collector_ms_per_frame": {k.removesuffix("_s"): round(v / frames * 1e3, 3)
                                       for k, v in col["timing_s"].items()},
            "q_tau_pass_rate_of_this_expert": round(tot["q_passed"] / max(tot["attempts"], 1), 3),
            "expert": {"iterations": col["expert"]["iterations"], "sha256": col["expert"]["sha256"][:16]},
            "settings": {"objects": args.objects, "episodes_per_object": args.episodes_per_object,
                         "episode_steps": args.episode_steps, "n_points": 1300, "core": core, "torch_threads": 1},
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(result, indent=2))
    bench_run.write(args.json, figures(result), result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
