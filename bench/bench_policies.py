"""Latency of one action chunk (10 DDIM steps, batch 1, one CPU thread) and training samples/s for
DP (LeRobot diffusion), DP3 and DP-U3R with the same UNet, schedule and horizon, measured in one run.

    .venv/bin/python bench/bench_policies.py                 # the shipped configs/policies/*.json
    .venv/bin/python bench/bench_policies.py --down-dims 64 128 --point-mlp-dims 64 256 --train-steps 0
    .venv/bin/python bench/bench_policies.py --components     # one UNet call / the encoder alone
    .venv/bin/python bench/bench_policies.py --rounds 1 --iters 2 --online-chunks 2 --train-steps 1  # smoke test

Policies are randomly initialised (latency does not depend on the weights). Every measurement alternates
the policies / variants call by call, so a shared, busy CPU biases none of them, and records both wall
time and this thread's CPU time (``time.thread_time``: what the call itself used, without the time the
OS gave to other processes). Variants:
- "stock": LeRobot's sampling loop (``DiffusionModel.conditional_sample``: its UNet, ``scheduler.step``);
- "fast": the packed UNet + DDIM path of ``lerobot_telecatch.policies.fast_unet`` for all three;
- "online": ``select_action`` on a stream of new frames, the tick that computes a chunk (fast path; the
  point-cloud policies encode only the newest frame there, the other one was encoded a tick earlier).
Offline chunks get a new observation every call (no frame feature can be reused).
"""
from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import asdict
from pathlib import Path

import torch

from lerobot_telecatch.core.keys import ACTION, ACTION_IS_PAD
from lerobot_telecatch.policies.latency import (
    distinct_inputs,
    interleaved_latency,
    make_policies,
    online_latency,
    param_count,
    shipped_policy_fields,
    use_fast_sampling,
)

from _common import BenchRun, Figure, add_json_option
from unfold_gemm_unet import CachedConditioningUnet, make_unfold_gemm_unet

ROOT = Path(__file__).resolve().parents[1]


def training_throughput(policies: dict, batch_size: int, steps: int) -> dict[str, dict[str, float]]:
    """Forward + backward + Adam step on in-memory random normalised batches, the policies alternating step
    by step (a busy CPU biases none of them): samples/s from the median wall time and from the median of this
    thread's CPU time (``time.thread_time``: without the time the OS gave to other processes)."""
    runs = {}
    for name, policy in policies.items():
        cfg = policy.config
        g = torch.Generator().manual_seed(0)
        batch = {k: torch.rand((batch_size, cfg.n_obs_steps, *ft.shape), generator=g) * 2 - 1
                 for k, ft in cfg.input_features.items()}
        batch[ACTION] = torch.rand((batch_size, cfg.horizon, cfg.action_feature.shape[0]), generator=g) * 2 - 1
        batch[ACTION_IS_PAD] = torch.zeros((batch_size, cfg.horizon), dtype=torch.bool)
        runs[name] = (policy, batch, torch.optim.Adam(policy.parameters(), lr=1e-4), [], [])
    for policy, *_rest in runs.values():
        policy.train()
    for i in range(steps + 1):                                   # step 0 warms up
        for policy, batch, opt, walls, cpus in runs.values():
            start, start_cpu = time.perf_counter(), time.thread_time()
            loss, _ = policy.forward(batch)
            loss.backward()
            opt.step()
            opt.zero_grad()
            if i:
                cpus.append(time.thread_time() - start_cpu)
                walls.append(time.perf_counter() - start)
    for policy, *_rest in runs.values():
        policy.eval()
    return {name: {"wall": batch_size / statistics.median(walls), "cpu": batch_size / statistics.median(cpus)}
            for name, (_p, _b, _o, walls, cpus) in runs.items()}


def all_points(fields: dict[str, dict]) -> dict[str, dict]:
    """The shipped policy fields with every point of the cloud read by the encoder (``encoder_points=None``)."""
    return {name: {**f, "encoder_points": None} if "encoder_points" in f else dict(f) for name, f in fields.items()}


def components(policies: dict, n_iter: int) -> dict[str, dict[str, float]]:
    """CPU / wall ms of one UNet call (LeRobot's module, the earlier unfold-GEMM path, the packed path) and
    of the point encoder alone on 2 x 1300 points (module path + max-pool, inference path), interleaved."""
    from lerobot_telecatch.policies.fast_unet import PackedUnet1d
    from lerobot_telecatch.policies.pointcloud_encoder import max_pool_points

    model = policies["DP-U3R"].diffusion
    g_dim = model.unet.down_modules[0][0].cond_encoder[-1].in_features - model.config.diffusion_step_embed_dim
    x = torch.randn(1, model.config.horizon, model.config.action_feature.shape[0])   # (1, T, A)
    g, t = torch.randn(1, g_dim), torch.tensor([50])
    gemm = CachedConditioningUnet(make_unfold_gemm_unet(model.unet))
    packed = PackedUnet1d(model.unet)
    pts = torch.rand(2, model.config.num_points, 3) * 2 - 1
    fns = {"unet_call/lerobot": lambda: model.unet(x, t, global_cond=g),
           "unet_call/unfold_gemm (previous fast path)": lambda: gemm(x, t),
           "unet_call/packed": lambda: packed(x, film)}
    for name in ("DP3", "DP-U3R"):
        enc = policies[name].diffusion.pc_encoder
        fns[f"encoder/{name}/module"] = lambda enc=enc: max_pool_points(enc.point_mlp.net(pts))
        fns[f"encoder/{name}/inference"] = lambda enc=enc: enc(pts)
    with torch.inference_mode():
        gemm.set_global_cond(g)
        packed.refresh()
        film = packed.film(g, t)[0]
        for name, f in fns.items():  # every UNet path computes LeRobot's output
            if name.startswith("unet_call/"):
                torch.testing.assert_close(f(), fns["unet_call/lerobot"](), rtol=1e-4, atol=1e-5, msg=name)
            f()
        wall = {k: [] for k in fns}
        cpu = {k: [] for k in fns}
        for _ in range(n_iter):
            for k, f in fns.items():
                start, start_cpu = time.perf_counter(), time.thread_time()
                f()
                cpu[k].append((time.thread_time() - start_cpu) * 1e3)
                wall[k].append((time.perf_counter() - start) * 1e3)
    return {k: {"cpu_median_ms": statistics.median(cpu[k]), "cpu_min_ms": min(cpu[k]),
                "wall_median_ms": statistics.median(wall[k])} for k in fns}


def slug(policy: str) -> str:
    return policy.lower().replace("-", "")


def figures(result: dict) -> list[Figure]:
    lat, ratio = result["latency_ms"], result["ratio_dpu3r_over_dp"]
    figs = []
    for name in result["params_M"]:
        fast = lat[f"{name}/fast"]
        target = "<= 15" if name == "DP-U3R" else None
        figs += [Figure(f"policy_{slug(name)}_chunk_wall_ms", f"{name} chunk latency, 10 DDIM steps, batch 1, 1 thread "
                        "(fast path, wall median)", fast["wall_median_ms"], "ms", target),
                 Figure(f"policy_{slug(name)}_chunk_cpu_ms", f"{name} chunk latency (fast path, CPU median)",
                        fast["cpu_median_ms"], "ms")]
    figs += [Figure(f"policy_dpu3r_over_dp_{clock}", f"DP-U3R / DP chunk latency, same UNet (fast path, {clock})",
                    ratio[f"fast/{clock}_median_ms"], target="<= 1.2") for clock in ("wall", "cpu")]
    # what a control loop pays: select_action on a stream of frames, the cloud of the previous frame
    # already encoded (re-planning every tick costs this every tick)
    figs += [Figure(f"policy_dpu3r_over_dp_online_{clock}",
                    f"DP-U3R / DP chunk tick of select_action on a frame stream, same UNet (fast path, {clock})",
                    ratio[f"online/{clock}_median_ms"], target="<= 1.2") for clock in ("wall", "cpu")]
    train, batch = result["train_samples_per_s"], result["train_batch"]
    figs += [Figure(f"policy_{slug(name)}_train_samples_per_s".replace(" ", "_").replace("(", "").replace(")", ""),
                    f"{name} training samples/s (batch {batch}, forward + backward + Adam, wall)",
                    value["wall"], "samples/s") for name, value in train.items()]
    for name in ("DP3", "DP-U3R"):
        if name in train and "DP" in train:
            figs.append(Figure(f"policy_{slug(name)}_over_dp_train_cpu",
                               f"{name} / DP training samples/s, same UNet, batch {batch} (thread CPU time)",
                               train[name]["cpu"] / train["DP"]["cpu"], target=">= 0.3"))
    return figs


def component_figures(comp: dict) -> list[Figure]:
    return [Figure("policy_component_" + name.split(" ")[0].replace("/", "_").replace("-", "").lower(),
                   f"{name} (CPU median)", v["cpu_median_ms"], "ms") for name, v in comp.items()]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config-dir", type=Path, default=ROOT / "configs" / "policies")
    ap.add_argument("--down-dims", type=int, nargs="+", default=None, help="override the shipped UNet")
    ap.add_argument("--kernel-size", type=int, default=None)
    ap.add_argument("--point-mlp-dims", type=int, nargs="+", default=None, help="override both encoders")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--iters", type=int, default=10, help="chunks per policy and variant per round")
    ap.add_argument("--online-chunks", type=int, default=6)
    ap.add_argument("--train-batch", type=int, default=16)
    ap.add_argument("--train-steps", type=int, default=2, help="0: skip the training throughput")
    ap.add_argument("--components", action="store_true", help="only one UNet call / the encoder alone")
    add_json_option(ap, default=ROOT / "outputs" / "bench" / "policies.json", alias="--out")
    args = ap.parse_args()
    bench_run = BenchRun()
    torch.set_num_threads(1)
    torch.manual_seed(0)

    overrides = {}
    if args.kernel_size is not None:
        overrides["kernel_size"] = args.kernel_size
    shipped = shipped_policy_fields(args.config_dir)
    build = dict(per_policy=shipped, down_dims=args.down_dims, point_mlp_dims=args.point_mlp_dims, **overrides)
    stock = make_policies(**build, fast_inference=False, cache_frame_features=False)
    fast = make_policies(**build)
    if args.components:
        comp = components(fast, n_iter=20 * args.iters)
        print(f"UNet {fast['DP-U3R'].config.down_dims} k{fast['DP-U3R'].config.kernel_size}, encoders "
              f"{fast['DP-U3R'].config.point_mlp_dims}")
        for k, v in comp.items():
            print(f"{k:48s} cpu median {v['cpu_median_ms']:6.3f} min {v['cpu_min_ms']:6.3f}  wall median "
                  f"{v['wall_median_ms']:6.3f} ms")
        bench_run.write(args.json.with_name(args.json.stem + "_components.json"), component_figures(comp),
                        {"components": comp})
        return
    for name, pol in fast.items():
        pol.load_state_dict(stock[name].state_dict())
        if name == "DP":
            use_fast_sampling(pol)
    inputs = {name: distinct_inputs(pol) for name, pol in stock.items()}

    offline: dict[str, list[dict]] = {}
    online: dict[str, list[dict]] = {}
    for _ in range(args.rounds):
        cases = {f"{n}/{v}": (pols[n], inputs[n]) for n in stock for v, pols in (("stock", stock), ("fast", fast))}
        for key, lat in interleaved_latency(cases, n_warmup=2, n_iter=args.iters).items():
            offline.setdefault(key, []).append(asdict(lat))
        on = online_latency(fast, n_chunks=args.online_chunks)
        for name, kinds in on.items():
            online.setdefault(f"{name}/online", []).append(asdict(kinds["chunk_tick"]))
            online.setdefault(f"{name}/online_other_ticks", []).append(asdict(kinds["other_ticks"]))

    # same actions on both paths (same weights, same prior noise)
    max_diff = {}
    for name in stock:
        noise = torch.randn(1, stock[name].config.horizon, stock[name].config.action_feature.shape[0],
                            generator=torch.Generator().manual_seed(1))
        stock[name].reset()
        fast[name].reset()
        with torch.inference_mode():
            a = stock[name].predict_action_chunk(inputs[name][0], noise=noise)
            b = fast[name].predict_action_chunk(inputs[name][0], noise=noise)
        max_diff[name] = float((a - b).abs().max())
    train = {}
    if args.train_steps > 0:  # the shipped configs, and the point-cloud policies reading all 1300 points
        full = make_policies(**{**build, "per_policy": all_points(shipped)}, fast_inference=False,
                             cache_frame_features=False)
        train = training_throughput({**stock, **{f"{n} (1300 points)": full[n] for n in ("DP3", "DP-U3R")}},
                                    args.train_batch, args.train_steps)

    def med(rows, field):
        return statistics.median(r[field] for r in rows)

    summary = {k: {"wall_median_ms": med(v, "median_ms"), "wall_p90_ms": med(v, "p90_ms"),
                   "wall_min_ms": min(r["min_ms"] for r in v), "cpu_median_ms": med(v, "cpu_median_ms"),
                   "cpu_min_ms": min(r["cpu_min_ms"] for r in v)}
               for k, v in {**offline, **online}.items()}
    ratios = {}
    for variant in ("stock", "fast", "online"):
        for clock in ("wall_median_ms", "cpu_median_ms"):
            ratios[f"{variant}/{clock}"] = summary[f"DP-U3R/{variant}"][clock] / summary[f"DP/{variant}"][clock]
    cfg = fast["DP-U3R"].config
    result = {
        "threads": 1,
        "unet": {"down_dims": list(cfg.down_dims), "kernel_size": cfg.kernel_size, "n_groups": cfg.n_groups,
                 "diffusion_step_embed_dim": cfg.diffusion_step_embed_dim},
        "point_mlp_dims": {"DP3": list(fast["DP3"].config.point_mlp_dims), "DP-U3R": list(cfg.point_mlp_dims)},
        "batch": 1, "num_inference_steps": cfg.num_inference_steps, "horizon": cfg.horizon,
        "n_obs_steps": cfg.n_obs_steps, "n_action_steps": cfg.n_action_steps,
        "rounds": args.rounds, "iters_per_round": args.iters,
        "latency_ms": summary, "latency_rounds": {**offline, **online},
        "ratio_dpu3r_over_dp": ratios,
        "fast_vs_stock_max_abs_action_diff": max_diff,
        "params_M": {n: {"total": param_count(p) / 1e6, "unet": param_count(p.diffusion.unet) / 1e6,
                         "encoder": (param_count(p.diffusion.pc_encoder) / 1e6
                                     if hasattr(p.diffusion, "pc_encoder") else 0.0)}
                     for n, p in stock.items()},
        "train_samples_per_s": train, "train_batch": args.train_batch,
    }
    bench_run.write(args.json, figures(result), result)
    print(f"UNet {result['unet']}  encoders {result['point_mlp_dims']}")
    print("| policy | params M (UNet) | stock wall / cpu | fast wall / cpu | online chunk tick wall / cpu "
          "| fast p90 wall | max abs action diff | train samples/s |")
    print("|---|---|---|---|---|---|---|---|")
    for n in stock:
        s, f, o = (summary[f"{n}/{v}"] for v in ("stock", "fast", "online"))
        pm = result["params_M"][n]
        print(f"| {n} | {pm['total']:.2f} ({pm['unet']:.2f}) | {s['wall_median_ms']:.1f} / {s['cpu_median_ms']:.1f} | "
              f"{f['wall_median_ms']:.1f} / {f['cpu_median_ms']:.1f} | {o['wall_median_ms']:.1f} / "
              f"{o['cpu_median_ms']:.1f} | {f['wall_p90_ms']:.1f} | {max_diff[n]:.1e} | "
              f"{train.get(n, {}).get('wall', float('nan')):.1f} |")
    print("DP-U3R / DP: " + ", ".join(f"{k} {v:.2f}" for k, v in ratios.items()))
    if train:
        print(f"\n| training, batch {args.train_batch} | samples/s wall | samples/s CPU | / DP (CPU) |\n|---|---|---|---|")
        for n, v in train.items():
            print(f"| {n} | {v['wall']:.1f} | {v['cpu']:.1f} | {v['cpu'] / train['DP']['cpu']:.3f} |")


if __name__ == "__main__":
    main()
