"""Latency of one action chunk (10 DDIM steps, batch 1, one CPU thread) and training samples/s for
DP (LeRobot diffusion), DP3 and DP-U3R with the same UNet, schedule and horizon, measured in one run.

    .venv/bin/python bench/bench_policies.py [--down-dims 64 128 256] [--out outputs/bench/policies.json]

Policies are randomly initialised (latency does not depend on the weights). The rounds interleave the
policies so a shared, busy CPU biases none of them. "stock" = LeRobot's sampling loop, "fast" = the
GEMM-conv UNet with cached FiLM conditioning (lerobot_telecatch.policies.fast_unet) for all three.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import torch

from lerobot_telecatch.policies.latency import chunk_inputs, chunk_latency, make_policies, use_fast_sampling


def training_samples_per_s(policy, batch_size: int, steps: int) -> float:
    """Forward + backward + Adam step on in-memory random normalised batches."""
    cfg = policy.config
    g = torch.Generator().manual_seed(0)
    batch = {k: torch.rand((batch_size, cfg.n_obs_steps, *ft.shape), generator=g) * 2 - 1
             for k, ft in cfg.input_features.items()}
    batch["action"] = torch.rand((batch_size, cfg.horizon, cfg.action_feature.shape[0]), generator=g) * 2 - 1
    batch["action_is_pad"] = torch.zeros((batch_size, cfg.horizon), dtype=torch.bool)
    opt = torch.optim.Adam(policy.parameters(), lr=1e-4)
    policy.train()
    times = []
    for i in range(steps + 1):
        start = time.perf_counter()
        loss, _ = policy.forward(batch)
        loss.backward()
        opt.step()
        opt.zero_grad()
        if i:
            times.append(time.perf_counter() - start)
    policy.eval()
    return batch_size / statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--down-dims", type=int, nargs="+", default=[64, 128, 256])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--iters", type=int, default=15)
    ap.add_argument("--train-batch", type=int, default=64)
    ap.add_argument("--train-steps", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("outputs/bench/policies.json"))
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)

    stock = make_policies(down_dims=tuple(args.down_dims), fast_inference=False)
    fast = make_policies(down_dims=tuple(args.down_dims))
    for name, pol in fast.items():
        fast[name].load_state_dict(stock[name].state_dict())
        if name == "DP":
            use_fast_sampling(pol)
    inputs = {name: chunk_inputs(pol) for name, pol in stock.items()}
    samples: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        for name in stock:
            for variant, pols in (("stock", stock), ("fast", fast)):
                lat = chunk_latency(pols[name], inputs[name], n_warmup=3, n_iter=args.iters)
                samples.setdefault(f"{name}/{variant}", []).append(lat.median_ms)
    # same actions on both paths (same weights, same prior noise)
    max_diff = {}
    for name in stock:
        noise = torch.randn(1, stock[name].config.horizon, stock[name].config.action_feature.shape[0],
                            generator=torch.Generator().manual_seed(1))
        with torch.inference_mode():
            a = stock[name].diffusion.generate_actions(inputs[name], noise=noise)
            b = fast[name].diffusion.generate_actions(inputs[name], noise=noise)
        max_diff[name] = float((a - b).abs().max())
    train = {name: training_samples_per_s(pol, args.train_batch, args.train_steps) for name, pol in stock.items()}
    result = {
        "down_dims": args.down_dims, "threads": 1, "batch": 1,
        "num_inference_steps": stock["DP-U3R"].config.num_inference_steps,
        "horizon": stock["DP-U3R"].config.horizon, "n_obs_steps": stock["DP-U3R"].config.n_obs_steps,
        "load_avg_1min": os.getloadavg()[0],
        "chunk_ms_median": {k: statistics.median(v) for k, v in samples.items()},
        "chunk_ms_rounds": samples,
        "fast_vs_stock_max_abs_action_diff": max_diff,
        "params_M": {n: sum(p.numel() for p in pol.parameters()) / 1e6 for n, pol in stock.items()},
        "train_samples_per_s": train, "train_batch": args.train_batch,
    }
    med = result["chunk_ms_median"]
    result["ratio_dpu3r_over_dp"] = {v: med[f"DP-U3R/{v}"] / med[f"DP/{v}"] for v in ("stock", "fast")}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"down_dims={args.down_dims}  load avg {result['load_avg_1min']:.2f}")
    print("| policy | params (M) | chunk ms, stock | chunk ms, fast | fast vs stock max |a| diff | train samples/s |")
    print("|---|---|---|---|---|---|")
    for n in stock:
        print(f"| {n} | {result['params_M'][n]:.2f} | {med[n + '/stock']:.1f} | {med[n + '/fast']:.1f} | "
              f"{max_diff[n]:.1e} | {train[n]:.1f} |")
    print(f"DP-U3R / DP: stock {result['ratio_dpu3r_over_dp']['stock']:.2f}, "
          f"fast {result['ratio_dpu3r_over_dp']['fast']:.2f}")


if __name__ == "__main__":
    main()
