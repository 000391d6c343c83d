"""DAIM's overhead on one action-chunk inference: the same random-weight LeRobot diffusion policy with and
without DAIM attached, interleaved in the same process, one torch thread. Prints JSON (and writes it to --json).

    .venv/bin/python bench/bench_daim.py [--reps 30] [--sizes tiny,default] [--json outputs/bench/daim.json]
    .venv/bin/python bench/bench_daim.py --reps 3 --sizes tiny --hook-reps 100   # smoke test
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from lerobot_telecatch.daim.denoise_hook import (OBJECT_DYNAMICS_KEY, TELEOP_ACTION_KEY, TELEOP_VALID_KEY,
                                                 attach_daim)
from lerobot_telecatch.daim.schedule import DAIMConfig
from lerobot_telecatch.daim.testing import tiny_diffusion_policy

from _common import BenchRun, Figure, add_json_option

SIZES = {"tiny": (32, 64), "small": (128, 256, 512), "default": (512, 1024, 2048)}  # LeRobot's default UNet


def bench(size: str, reps: int, mixer: str) -> dict:
    policy = tiny_diffusion_policy(seed=0, down_dims=SIZES[size], horizon=16, n_action_steps=8,
                                   num_inference_steps=10)
    g = torch.Generator().manual_seed(0)
    batch = {"observation.state": torch.randn(1, 2, 30, generator=g),
             "observation.environment_state": torch.randn(1, 2, 31, generator=g),
             TELEOP_ACTION_KEY: torch.rand(1, 26, generator=g) * 2 - 1, TELEOP_VALID_KEY: torch.ones(1, 1),
             OBJECT_DYNAMICS_KEY: torch.tensor([[0.1, 0.0, -0.5, 1.0, 0.0, 0.0]])}
    noise = torch.randn(1, 16, 26, generator=g)
    plain, daim = [], []
    for _ in range(3):  # warm-up
        policy.predict_action_chunk(batch, noise=noise)
    for _ in range(reps):
        t = time.perf_counter()
        policy.predict_action_chunk(batch, noise=noise)
        plain.append(time.perf_counter() - t)
        handle = attach_daim(policy, DAIMConfig(mixer=mixer))
        t = time.perf_counter()
        policy.predict_action_chunk(batch, noise=noise)
        daim.append(time.perf_counter() - t)
        handle.detach()
        policy._daim_handle = None
    p, d = statistics.median(plain), statistics.median(daim)
    return {"size": size, "down_dims": SIZES[size], "mixer": mixer, "reps": reps, "denoise_steps": 10,
            "plain_ms": round(1000 * p, 3), "daim_ms": round(1000 * d, 3),
            "overhead_ms": round(1000 * (d - p), 3), "overhead_pct": round(100 * (d - p) / p, 2)}


def hook_cost_us(reps: int = 2000) -> float:
    """The hook's own work per chunk, without the UNet: context + weights + 10 mixing steps (median, us)."""
    from diffusers import DDIMScheduler

    from lerobot_telecatch.daim.denoise_hook import MixingScheduler

    policy = tiny_diffusion_policy(seed=0)
    handle = attach_daim(policy, DAIMConfig())
    batch = {TELEOP_ACTION_KEY: torch.rand(1, 26), TELEOP_VALID_KEY: torch.ones(1, 1),
             OBJECT_DYNAMICS_KEY: torch.tensor([[0.1, 0.0, -0.5, 1.0, 0.0, 0.0]])}
    sched = MixingScheduler(DDIMScheduler(num_train_timesteps=100), DAIMConfig())
    x, out = torch.randn(1, 16, 26), torch.randn(1, 16, 26)
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        sched.context = handle.build_context(batch)
        sched.inner.num_inference_steps = 10
        sched.set_timesteps(10)
        for sched.k in range(1, 11):
            sched._mix(out)
        times.append(time.perf_counter() - t)
    # subtract the bare scheduler's set_timesteps (also paid without DAIM)
    bare = []
    for _ in range(reps):
        t = time.perf_counter()
        sched.inner.set_timesteps(10)
        bare.append(time.perf_counter() - t)
    return round(1e6 * (statistics.median(times) - statistics.median(bare)), 1)


def figures(out: dict) -> list[Figure]:
    figs = [Figure(f"daim_overhead_pct_{r['size']}", f"DAIM overhead on one chunk, UNet {tuple(r['down_dims'])} "
                   f"({r['reps']} reps, interleaved)", r["overhead_pct"], "%", "<= 3") for r in out["results"]]
    return figs + [Figure("daim_hook_us_per_chunk", "DAIM hook alone per chunk (context, weights, 10 blends)",
                          out["hook_only_us_per_chunk"], "us")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--sizes", default="tiny,small,default")
    ap.add_argument("--mixer", default="daim")
    ap.add_argument("--hook-reps", type=int, default=2000, help="repetitions timing the hook alone")
    add_json_option(ap)
    args = ap.parse_args()
    bench_run = BenchRun()
    torch.set_num_threads(1)
    rows = [bench(s, args.reps if s != "default" else max(5, args.reps // 3), args.mixer)
            for s in args.sizes.split(",")]
    out = {"torch_threads": torch.get_num_threads(), "hook_only_us_per_chunk": hook_cost_us(args.hook_reps),
           "results": rows}
    print(json.dumps(out, indent=2))
    bench_run.write(args.json, figures(out), out)


if __name__ == "__main__":
    main()
