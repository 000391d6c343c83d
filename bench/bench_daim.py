"""DAIM's overhead on one action-chunk inference: the same random-weight LeRobot diffusion policy with and
without DAIM attached, interleaved in the same process, one torch thread. Prints JSON (and writes it to --json).

    .venv/bin/python bench/bench_daim.py [--reps 30] [--sizes dp_u3r,tiny,default] [--json outputs/bench/daim.json]
    .venv/bin/python bench/bench_daim.py --reps 3 --sizes tiny --hook-reps 100   # smoke test
"""
from __future__ import annotations

import argparse
import copy
import json
import statistics
import sys
import time

import torch

from lerobot_telecatch.core.keys import OBS_ENV_STATE, OBS_STATE
from lerobot_telecatch.daim.denoise_hook import (OBJECT_DYNAMICS_KEY, OBJECT_RELATIVE_KEY, TELEOP_ACTION_KEY,
                                                 TELEOP_VALID_KEY, action_normalizer_from_stats, attach_daim)
from lerobot_telecatch.daim.schedule import DAIMConfig

from _common import REPO, BenchRun, Figure, add_json_option

sys.path.insert(0, str(REPO / "tests"))  # the tests' tiny random-weight policy: tests/tiny_policy.py
from tiny_policy import tiny_diffusion_policy  # noqa: E402

SIZES = {"tiny": (32, 64), "small": (128, 256, 512), "default": (512, 1024, 2048)}  # LeRobot's default UNet


def _teleop_keys(batch: dict, g: torch.Generator) -> dict:
    return {**batch, TELEOP_ACTION_KEY: torch.rand(1, 26, generator=g) * 2 - 1, TELEOP_VALID_KEY: torch.ones(1, 1),
            OBJECT_DYNAMICS_KEY: torch.tensor([[0.1, 0.0, -0.5, 1.0, 0.0, 0.0]]),
            # held in the hand (handover's per-dimension weights: its dearer path; guarded's earned weight)
            OBJECT_RELATIVE_KEY: torch.tensor([[0.04, 0.02, 0.0, -0.05]])}


def interleaved(policy, batches: list[dict], reps: int, mixer: str) -> dict:
    """Median ms of one chunk of ``policy`` and of a copy with the mixer attached (same weights), calls
    alternating; the observation cycles through ``batches`` (distinct frames: a point-cloud policy encodes
    them anew)."""
    mixed = copy.deepcopy(policy)
    # a MIN_MAX action normaliser as the live loop attaches from the checkpoint's preprocessor stats
    lo = -1.0 - torch.rand(26, generator=torch.Generator().manual_seed(2))
    attach_daim(mixed, DAIMConfig(mixer=mixer),
                action_normalizer=action_normalizer_from_stats({"min": lo, "max": -lo}, "MIN_MAX"))
    noise = torch.randn(1, policy.config.horizon, 26, generator=torch.Generator().manual_seed(1))
    times = {"plain": [], "daim": []}
    with torch.inference_mode():
        for i in range(3 + reps):  # 3 warm-up rounds
            batch = batches[i % len(batches)]
            for name, pol in (("plain", policy), ("daim", mixed)):
                t = time.perf_counter()
                if name == "daim":  # guarded / steady: the per-tick update select_action runs (a no-op otherwise)
                    mixed._daim_handle.control_tick(batch)
                pol.predict_action_chunk(dict(batch), noise=noise)
                if i >= 3:
                    times[name].append(time.perf_counter() - t)
    p, d = statistics.median(times["plain"]), statistics.median(times["daim"])
    return {"mixer": mixer, "reps": reps, "denoise_steps": policy.config.num_inference_steps,
            "plain_ms": round(1000 * p, 3), "daim_ms": round(1000 * d, 3),
            "overhead_ms": round(1000 * (d - p), 3), "overhead_pct": round(100 * (d - p) / p, 2)}


def bench(size: str, reps: int, mixer: str) -> dict:
    """LeRobot's ``diffusion`` (stock sampling loop) with a UNet of ``SIZES[size]``."""
    policy = tiny_diffusion_policy(seed=0, down_dims=SIZES[size], horizon=16, n_action_steps=8,
                                   num_inference_steps=10)
    g = torch.Generator().manual_seed(0)
    batch = _teleop_keys({OBS_STATE: torch.randn(1, 2, 30, generator=g),
                          OBS_ENV_STATE: torch.randn(1, 2, 31, generator=g)}, g)
    return {"size": size, "down_dims": SIZES[size], **interleaved(policy, [batch], reps, mixer)}


def bench_shipped_dp_u3r(reps: int, mixer: str) -> dict:
    """The shipped ``dp_u3r`` config on its packed fast sampling path, the policy the live loop runs; every
    chunk gets two new clouds to encode (an offline chunk: the online one encodes one)."""
    from lerobot_telecatch.policies.latency import distinct_inputs, make_policies, shipped_policy_fields

    torch.manual_seed(0)
    policy = make_policies(per_policy=shipped_policy_fields(REPO / "configs" / "policies"))["DP-U3R"]
    g = torch.Generator().manual_seed(0)
    batches = [_teleop_keys(b, g) for b in distinct_inputs(policy, n=4, seed=1)]
    return {"size": "dp_u3r", "down_dims": list(policy.config.down_dims), **interleaved(policy, batches, reps, mixer)}


def hook_cost_us(reps: int = 2000, mixer: str = "daim") -> float:
    """The hook's own work per chunk, without the UNet: context + weights + 10 mixing steps (median, us);
    ``guarded`` also its per-tick authority update."""
    from diffusers import DDIMScheduler

    from lerobot_telecatch.daim.denoise_hook import MixingScheduler

    policy = tiny_diffusion_policy(seed=0)
    handle = attach_daim(policy, DAIMConfig(mixer=mixer))
    batch = {TELEOP_ACTION_KEY: torch.rand(1, 26), TELEOP_VALID_KEY: torch.ones(1, 1),
             OBJECT_DYNAMICS_KEY: torch.tensor([[0.1, 0.0, -0.5, 1.0, 0.0, 0.0]]),
             OBJECT_RELATIVE_KEY: torch.tensor([[0.04, 0.02, 0.0, -0.05]])}
    sched = MixingScheduler(DDIMScheduler(num_train_timesteps=100), DAIMConfig(mixer=mixer))
    out = torch.randn(1, 16, 26)
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        handle.control_tick(batch)  # guarded / steady: select_action's per-tick update, one per chunk at n_action_steps=1
        sched.context = handle.build_context(batch)
        sched.inner.num_inference_steps = 10
        sched.set_timesteps(10)
        sched.k = 0
        for _ in range(10):
            sched.after_step(out)
        times.append(time.perf_counter() - t)
    # subtract the bare scheduler's set_timesteps (also paid without DAIM)
    bare = []
    for _ in range(reps):
        t = time.perf_counter()
        sched.inner.set_timesteps(10)
        bare.append(time.perf_counter() - t)
    return round(1e6 * (statistics.median(times) - statistics.median(bare)), 1)


def figures(out: dict) -> list[Figure]:
    def label(r: dict) -> str:
        model = ("shipped DP-U3R, fast path" if r["size"] == "dp_u3r" else "LeRobot diffusion, stock loop")
        return (f"mixer {r['mixer']} overhead on one chunk, {model}, UNet {tuple(r['down_dims'])} "
                f"({r['reps']} reps, interleaved)")

    tag = "" if out["mixer"] == "daim" else f"_{out['mixer']}"
    figs = [Figure(f"daim_overhead_pct_{r['size']}{tag}", label(r), r["overhead_pct"], "%",
                   "<= 3" if out["mixer"] == "daim" else None) for r in out["results"]]
    return figs + [Figure(f"daim_hook_us_per_chunk{tag}", f"mixer {out['mixer']} hook alone per chunk (context, "
                          "weights, 10 blends)", out["hook_only_us_per_chunk"], "us")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--sizes", default="dp_u3r,tiny,small,default",
                    help="dp_u3r = the shipped DP-U3R on its fast path; the others: LeRobot diffusion UNet sizes")
    ap.add_argument("--mixer", default="daim")
    ap.add_argument("--hook-reps", type=int, default=2000, help="repetitions timing the hook alone")
    add_json_option(ap)
    args = ap.parse_args()
    bench_run = BenchRun()
    torch.set_num_threads(1)
    rows = [bench_shipped_dp_u3r(5 * args.reps, args.mixer) if s == "dp_u3r" else  # ~9 ms chunks: cheap
            bench(s, args.reps if s != "default" else max(5, args.reps // 3), args.mixer)
            for s in args.sizes.split(",")]
    out = {"torch_threads": torch.get_num_threads(), "mixer": args.mixer,
           "hook_only_us_per_chunk": hook_cost_us(args.hook_reps, args.mixer),
           "results": rows}
    print(json.dumps(out, indent=2))
    bench_run.write(args.json, figures(out), out)


if __name__ == "__main__":
    main()
