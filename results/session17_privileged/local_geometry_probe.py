"""Exploration (no protocol, not a headline): random point MLPs reading per-point local geometry (the covariance of
each point's k nearest neighbours, scaled) with or without xyz, probed as session 15's encoder study (its cached
frames, `feature_probe.probe_scores`). Output: local_geometry_probe.md.

    python results/session17_privileged/local_geometry_probe.py > local_geometry_probe.md
"""
import sys, argparse, json
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "session15_pointclouds"))
import numpy as np, torch
import object_recon_study as study
from lerobot_telecatch.policies.feature_probe import ProbeConfig, probe_scores
from lerobot_telecatch.policies.pointcloud_encoder import PointMLP
from lerobot_telecatch.policies.point_subset import strided_point_indices

def knn_offsets(p, k):  # (B,N,3) -> (B,N,k,3) neighbours minus the point
    d = torch.cdist(p, p)
    idx = d.topk(k + 1, largest=False).indices[..., 1:]          # (B,N,k)
    nb = torch.gather(p.unsqueeze(1).expand(-1, p.shape[1], -1, -1), 2, idx.unsqueeze(-1).expand(-1, -1, -1, 3))
    return nb - p.unsqueeze(2)

def local_cov(p, k):
    off = knn_offsets(p, k)
    off = off - off.mean(2, keepdim=True)
    c = off.transpose(-1, -2) @ off / k                              # (B,N,3,3)
    iu = torch.triu_indices(3, 3)
    return c[..., iu[0], iu[1]]                                       # (B,N,6)

torch.set_num_threads(2)
frames = study.cached_frames(argparse.Namespace(cache="/work/s15/study_cache", episodes=20, stride=2, seed=0))
pf = study.probe_frames(frames)
palm = study.normalised(torch.as_tensor(frames["palm_pos"])).float()[:, None]
world = study.normalised(torch.as_tensor(frames["cloud"]))
view_idx = strided_point_indices(1300, 256)
cfg = ProbeConfig(seed=0)
near = frames["palm_distance"] < 0.15
out = {}
for frame in ("world", "palm"):
    clouds = (world if frame == "world" else world - palm).index_select(1, view_idx)
    for k in (8, 16):
        for scale in (10.0, 30.0):
            feats = []
            for i in range(0, len(clouds), 256):
                p = clouds[i:i+256]
                feats.append(torch.cat([p, scale * local_cov(p, k)], -1))
            x = torch.cat(feats)
            for variant in ("cov_only", "xyz+cov"):
                inp = x[..., 3:] if variant == "cov_only" else x
                torch.manual_seed(0)
                mlp = PointMLP(inp.shape[-1], (32, 256)).eval()
                with torch.no_grad():
                    f = torch.cat([mlp(inp[i:i+512]).max(-2).values for i in range(0, len(inp), 512)]).double().numpy()
                s = probe_scores(f, pf, cfg)
                key = f"{frame} k{k} s{scale} {variant}"
                out[key] = (s["category_accuracy"], s["position_r2"])
                print(key, round(s["category_accuracy"], 3), round(s["position_r2"], 3), flush=True)
