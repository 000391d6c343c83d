"""Issue 14 (PROTOCOL.md, addition 02:40): `object_recon_study.py`'s three reconstruction tasks, trained and
probed on views centred on the palm. The cached frames (with `palm_pos`), the study's `train`, `features` and
probes; `--tasks` splits the work over processes, `--collate` writes the table from their JSON files.

    python results/session15_pointclouds/palm_frame_study.py --cache /work/s15/study_cache --tasks per_point,chamfer &
    python results/session15_pointclouds/palm_frame_study.py --cache /work/s15/study_cache --tasks chamfer_object,random
    python results/session15_pointclouds/palm_frame_study.py --cache /work/s15/study_cache --collate
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

import object_recon_study as study
from lerobot_telecatch.policies.feature_probe import ProbeConfig, probe_scores

HERE = Path(__file__).parent


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", required=True)
    ap.add_argument("--tasks", default="per_point,chamfer,chamfer_object,random")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--collate", action="store_true")
    args = ap.parse_args()
    if args.collate:
        return collate()
    torch.set_num_threads(1)
    frames = study.cached_frames(argparse.Namespace(cache=args.cache, episodes=20, stride=2, seed=0))
    pf = study.probe_frames(frames)
    palm = study.normalised(torch.as_tensor(frames["palm_pos"])).float()[:, None]
    clouds = study.normalised(torch.as_tensor(frames["cloud"])) - palm            # (F, 1300, 3), palm frame
    masks = torch.as_tensor(frames["mask"])
    fit_rows = torch.as_tensor(np.flatnonzero(pf.fit))
    near = frames["palm_distance"] < 0.15
    cfg = ProbeConfig(seed=0)
    for task in args.tasks.split(","):
        if task == "random":
            enc, loss = study.make_encoder("random", 0).eval(), None
        else:
            enc, losses = study.train(task, clouds[fit_rows], masks[fit_rows], args.steps, 64, 0)
            loss = float(np.mean(losses[-200:]))
        f = study.features(enc, clouds)
        row = {"final_loss": loss, "all": probe_scores(f, pf, cfg), "near": probe_scores(f[near], study.subset(pf, near), cfg)}
        (HERE / f"palm_{task}.json").write_text(json.dumps(row, indent=1))
        print(task, round(row["all"]["category_accuracy"], 3), round(row["near"]["category_accuracy"], 3), flush=True)


def collate() -> None:
    lines = ["| encoder (trained alone on), palm frame | final loss | category acc. all / near | position R^2 (RMSE mm) "
             "| rotation R^2 (median deg) |", "|---|---|---|---|---|"]
    rows = {}
    for task in ("random", *study.TASKS):
        path = HERE / f"palm_{task}.json"
        if not path.exists():
            continue
        r = rows[task] = json.loads(path.read_text())
        a = r["all"]
        loss = "-" if r["final_loss"] is None else f"{r['final_loss']:.4f}"
        lines.append(f"| {task} | {loss} | {100 * a['category_accuracy']:.1f}% / {100 * r['near']['category_accuracy']:.1f}% | "
                     f"{a['position_r2']:.3f} ({a['position_rmse_mm']:.1f}) | {a['rotation_r2']:.3f} ({a['rotation_median_deg']:.0f}) |")
    (HERE / "palm_frame.json").write_text(json.dumps(rows, indent=1))
    (HERE / "palm_frame.md").write_text("\n".join(lines) + "\n")
    for task in rows:
        (HERE / f"palm_{task}.json").unlink()
    print("\n".join(lines))


if __name__ == "__main__":
    main()
