"""Chunk latency of this session's trained DP, DP-U3R (world frame) and DP-U3R palm checkpoints (issue 14's
latency target: DP-U3R chunk <= 15 ms and <= 1.2 x DP with the same UNet), interleaved call by call in one
process (``policies/latency.py``), one torch thread, distinct random normalised observations per chunk.

    OMP_NUM_THREADS=1 python results/session16_tracked/latency.py /work/s16/runs [rounds]
"""
from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path

import torch

from lerobot_telecatch.policies.latency import distinct_inputs, interleaved_latency, use_fast_sampling
from lerobot_telecatch.policies.runtime import load_policy

RUNS = {"DP": "dp", "DP-U3R": "dpu3r_world", "DP-U3R palm": "dpu3r_palm"}


def main(runs: Path, rounds: int = 3) -> None:
    torch.set_num_threads(1)
    policies = {k: load_policy(str(runs / v / "checkpoints" / "last" / "pretrained_model")).policy
                for k, v in RUNS.items()}
    use_fast_sampling(policies["DP"])  # the stock LeRobot diffusion gets the same no-grad sampling path
    cases = {k: (p, distinct_inputs(p, n=4)) for k, p in policies.items()}
    out = []
    for r in range(rounds):
        lat = interleaved_latency(cases, n_warmup=5, n_iter=40)
        row = {k: asdict(v) for k, v in lat.items()}
        row["ratio_dpu3r_dp"] = lat["DP-U3R"].median_ms / lat["DP"].median_ms
        row["ratio_palm_dp"] = lat["DP-U3R palm"].median_ms / lat["DP"].median_ms
        out.append(row)
        print(f"round {r}: " + ", ".join(f"{k} {v.median_ms:.2f} ms" for k, v in lat.items())
              + f"; DP-U3R / DP {row['ratio_dpu3r_dp']:.3f}, palm / DP {row['ratio_palm_dp']:.3f}", flush=True)
    (Path(__file__).parent / "latency.json").write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main(Path(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 3)
