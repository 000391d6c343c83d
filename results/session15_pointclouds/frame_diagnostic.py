"""Issue 14 diagnostic (PROTOCOL.md, addition 02:36): does the same random DP-U3R encoder's f^g know the object's
category once its input is centred? The cached frames of `object_recon_study.py` (`--cache`), its probes.

    python results/session15_pointclouds/frame_diagnostic.py --cache /work/s15/study_cache --out results/session15_pointclouds
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

import object_recon_study as study
from lerobot_telecatch.policies.feature_probe import ProbeConfig, probe_scores
from lerobot_telecatch.policies.point_subset import strided_point_indices


@torch.no_grad()
def f_g(enc, views: torch.Tensor) -> np.ndarray:
    return np.concatenate([enc(views[i:i + 512]).global_feature.double().numpy() for i in range(0, len(views), 512)])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", required=True)
    ap.add_argument("--out", default="results/session15_pointclouds")
    args = ap.parse_args()
    torch.set_num_threads(1)
    frames = study.cached_frames(argparse.Namespace(cache=args.cache, episodes=20, stride=2, seed=0))
    if "palm_pos" not in frames:  # a cache from before the palm was recorded: record again (the same frames)
        again = study.record_frames(20, 2, 0)
        assert np.array_equal(again["cloud"], frames["cloud"]) and np.array_equal(again["mask"], frames["mask"])
        np.savez(Path(args.cache) / "frames_e20_s2_0.npz", **again)
        frames = again
    pf = study.probe_frames(frames)
    clouds = study.normalised(torch.as_tensor(frames["cloud"]))
    index = strided_point_indices(study.N_POINTS, study.VIEW)
    view = clouds.index_select(1, index)                                          # (F, 256, 3)
    view_mask = torch.as_tensor(frames["mask"]).index_select(1, index)             # (F, 256)
    obj_only = study.object_only_views(clouds, view_mask)                           # (F, 256, 3)
    obj_centroid = obj_only.mean(1, keepdim=True)                                   # (F, 1, 3)
    palm = study.normalised(torch.as_tensor(frames["palm_pos"])).float()[:, None]   # (F, 1, 3) normalised
    inputs = {"object's points, catch-region frame (as the study's oracle)": obj_only,
              "object's points, centred on their centroid": obj_only - obj_centroid,
              "whole view, centred on the object's centroid": view - obj_centroid,
              "whole view, catch-region frame (the policy's input)": view,
              "whole view, centred on the palm": view - palm}
    enc = study.make_encoder("random", 0).eval()
    near = frames["palm_distance"] < 0.15
    cfg, rows = ProbeConfig(seed=0), {}
    for label, x in inputs.items():
        f = f_g(enc, x)
        rows[label] = {"all": probe_scores(f, pf, cfg), "near": probe_scores(f[near], study.subset(pf, near), cfg)}
        print(label, round(rows[label]["all"]["category_accuracy"], 3), round(rows[label]["near"]["category_accuracy"], 3),
              flush=True)
    lines = ["| random DP-U3R encoder, input | category acc. all / near | position R^2 | rotation R^2 (median deg) |",
             "|---|---|---|---|"]
    for label, r in rows.items():
        lines.append(f"| {label} | {100 * r['all']['category_accuracy']:.1f}% / {100 * r['near']['category_accuracy']:.1f}% | "
                     f"{r['all']['position_r2']:.3f} | {r['all']['rotation_r2']:.3f} ({r['all']['rotation_median_deg']:.0f}) |")
    out = Path(args.out)
    (out / "frame_diagnostic.json").write_text(json.dumps(rows, indent=1))
    (out / "frame_diagnostic.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
