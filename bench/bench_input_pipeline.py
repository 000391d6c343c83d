"""Training step time fed from a LeRobotDataset (with the policy's delta_timestamps, as lerobot-train
does) vs the same step fed from in-memory tensors; and LeRobot's own item read time for reference.

    .venv/bin/python bench/bench_input_pipeline.py [--policy dp_u3r] [--batch-size 32] [--steps 6]
    .venv/bin/python bench/bench_input_pipeline.py --batch-size 2 --steps 2 --episodes 4 --item-reads 20  # smoke test

The dataset has our schema (1300 x 3 cloud column) with synthetic values (reading speed does not
depend on them). The DataLoader runs in-process (num_workers=0) so all loading cost lands in the
measured step; the two feeds alternate step by step so a busy shared CPU biases neither.
"""
from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import lerobot_telecatch.plugins  # noqa: F401  (what every lerobot-* CLI imports; installs the fast reader)
from lerobot.configs import PreTrainedConfig
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot_telecatch.core.dataset_schema import ENV_STATE_NAMES, FPS, dataset_features
from lerobot_telecatch.core.keys import ACTION, OBS_ENV_STATE, OBS_POINT_CLOUD, OBS_STATE
from lerobot_telecatch.policies import fast_dataset

from _common import BenchRun, Figure, add_json_option

REPO = "telecatch/bench-input"


def write_dataset(root: Path, n_episodes: int, n_frames: int, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    feats = dataset_features([f"q{i}" for i in range(30)], [f"a{i}" for i in range(26)])
    ds = LeRobotDataset.create(REPO, fps=FPS, features=feats, root=root, use_videos=False)
    for ep in range(n_episodes):
        for t in range(n_frames):
            ds.add_frame({
                OBS_STATE: rng.standard_normal(30).astype(np.float32),
                OBS_ENV_STATE: rng.standard_normal(len(ENV_STATE_NAMES)).astype(np.float32),
                OBS_POINT_CLOUD: (rng.random((1300, 3)) * 0.5).astype(np.float32),
                ACTION: rng.uniform(-1, 1, 26).astype(np.float32),
                "next.reward": np.array([0.0], np.float32), "next.success": np.array([False]),
                "next.done": np.array([t == n_frames - 1]), "episode_split": np.array([int(ep % 6 == 5)]),
                "task": "catch the falling ball" if ep % 2 else "catch the falling teapot"})
        ds.save_episode()
    ds.finalize()


def policy_config(name: str):
    cls = PreTrainedConfig.get_choice_class(name)
    if name == "diffusion":
        shared = json.loads((Path(__file__).parents[1] / "configs/policies/diffusion.json").read_text())["policy"]
        shared.pop("type")
        return cls(device="cpu", **shared)
    return cls(device="cpu")


def item_ms(ds: LeRobotDataset, n: int, original: bool) -> float:
    idx = np.random.default_rng(1).integers(0, len(ds), n)
    start = time.perf_counter()
    for i in idx:
        fast_dataset.original_get_item(ds.reader, int(i)) if original else ds[int(i)]
    return (time.perf_counter() - start) / n * 1e3


def figures(res: dict) -> list[Figure]:
    setting = f"{res['policy']}, batch {res['batch_size']}"
    return [Figure(f"input_step_ratio_{res['policy']}", f"training step fed from the dataset / in-memory ({setting}, "
                   "median)", res["ratio_dataset_over_memory"], target="<= 1.1"),
            Figure(f"input_step_ratio_min_{res['policy']}", f"the same, ratio of the fastest steps ({setting})",
                   res["ratio_of_min_step_times"]),
            Figure("input_item_ms_fast_reader", "dataset item read, our fast reader", res["item_ms_fast_reader"], "ms"),
            Figure("input_item_ms_lerobot_reader", "dataset item read, LeRobot's reader", res["item_ms_lerobot_reader"],
                   "ms")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="dp_u3r", choices=["dp_u3r", "dp3", "diffusion"])
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--episodes", type=int, default=24)
    ap.add_argument("--item-reads", type=int, default=200, help="items read to time our reader (LeRobot's: 1/20)")
    add_json_option(ap, default="outputs/bench/input_pipeline.json", alias="--out")
    args = ap.parse_args()
    bench_run = BenchRun()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "ds"
        write_dataset(root, args.episodes, 50)
        cfg = policy_config(args.policy)
        probe = LeRobotDataset(REPO, root=root)
        deltas = resolve_delta_timestamps(cfg, probe.meta)
        ds = LeRobotDataset(REPO, root=root, delta_timestamps=deltas)
        policy = make_policy(cfg, ds_meta=ds.meta)
        pre, _ = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
        opt = torch.optim.Adam(policy.parameters(), lr=1e-4)
        loader = torch.utils.data.DataLoader(ds, batch_size=args.batch_size, shuffle=True, num_workers=0,
                                             generator=torch.Generator().manual_seed(0), drop_last=True)
        memory = [next(iter(loader)) for _ in range(2)]  # collated once, reused: the in-memory feed
        it = iter(loader)

        def step(raw_batch) -> None:
            loss, _ = policy.forward(pre(raw_batch))
            opt.zero_grad()
            loss.backward()
            opt.step()

        t_fetch = []

        def from_dataset() -> None:
            nonlocal it
            start = time.perf_counter()
            try:
                raw = next(it)
            except StopIteration:
                it = iter(loader)
                raw = next(it)
            t_fetch.append(time.perf_counter() - start)
            step(raw)

        policy.train()
        step(memory[0])  # warm-up
        t_ds, t_mem = [], []
        for i in range(args.steps):
            for feed, times in ((from_dataset, t_ds), (lambda: step(memory[i % 2]), t_mem)):
                start = time.perf_counter()
                feed()
                times.append(time.perf_counter() - start)
        fast_item = item_ms(ds, args.item_reads, original=False)
        orig_item = item_ms(ds, max(args.item_reads // 20, 1), original=True)
        res = {
            "policy": args.policy, "batch_size": args.batch_size, "steps": args.steps, "threads": 1,
            "num_workers": 0, "frames": len(ds),
            "step_s_median_dataset": statistics.median(t_ds), "step_s_median_memory": statistics.median(t_mem),
            "ratio_dataset_over_memory": statistics.median(t_ds) / statistics.median(t_mem),
            "ratio_of_min_step_times": min(t_ds) / min(t_mem),
            "fetch_s_median": statistics.median(t_fetch),
            "ratio_step_plus_fetch_over_step": 1 + statistics.median(t_fetch) / statistics.median(t_mem),
            "item_ms_fast_reader": fast_item, "item_ms_lerobot_reader": orig_item,
            "fast_reader_installed": fast_dataset.is_installed(),
        }
    print(json.dumps(res, indent=2))
    bench_run.write(args.json, figures(res), res)


if __name__ == "__main__":
    main()
