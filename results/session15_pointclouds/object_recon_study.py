"""Issue 14 study: which reconstruction task makes DP-U3R's global feature f^g know the object?

The DP-U3R point encoder (`U3REncoder`, the default policy's sizes: point MLP (32, 256), a 256-point view of the
1300-point cloud, 128 decoded points, sigma = 0.01) trained ALONE on one reconstruction task, then frozen and
probed linearly (`feature_probe.probe_scores`: category, object position, object rotation; episodes split per
object; every probe's penalty chosen on an inner split). Tasks:

- `per_point`: the present reading of Eq. 8 (the policy's default);
- `chamfer`: the clean cloud (hand and object) decoded from z alone, Chamfer loss (`--policy.reconstruction=chamfer`);
- `chamfer_object`: the same decoder, the loss against the OBJECT's points of the view only
  (`masked_chamfer_distance`; the camera knows which geom each ray hit), frames whose view holds no object point
  left out of the loss;
- `random`: the encoder as initialised (the same seed), untrained;
- the shipped `dp_u3r_shadow_beta` encoder (trained jointly with its diffusion loss, per_point), with its own
  normalisation (`feature_probe.global_features`).

Frames: the default ShadowHand expert (`expert_shadow_beta`) catching each of its 10 objects, `--episodes` seeded
episodes per object (seeds 20_000_000 + 1000 * object + episode: no other run uses them), every `--stride`-th
step; the cloud is cast by the env's own depth camera (`DepthCamera.cast`: points and geom ids) and resampled to
1300 points as the env does. The encoder is trained on the fitting episodes' frames only.

    python results/session15_pointclouds/object_recon_study.py --out results/session15_pointclouds
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_env_telecatch.config import headless_config
from lerobot_env_telecatch.objects import get_object
from lerobot_env_telecatch.point_cloud import CATCH_REGION, DepthCamera, resample_index
from lerobot_telecatch.core.episode import run_episode
from lerobot_telecatch.expert.checkpoint import ExpertPolicy, shipped_expert_dir
from lerobot_telecatch.expert.evaluate import ExpertActor, expert_slot
from lerobot_telecatch.policies import linear_probe as lp
from lerobot_telecatch.policies.feature_probe import ProbeConfig, ProbeFrames, _fit_episodes, global_features, probe_scores
from lerobot_telecatch.policies.point_reconstruction import masked_chamfer_distance
from lerobot_telecatch.policies.point_subset import gather_points, random_point_indices, strided_point_indices
from lerobot_telecatch.policies.pointcloud_encoder import U3REncoder

N_POINTS, VIEW = 1300, 256
LO, HI = (torch.tensor(b, dtype=torch.float32) for b in CATCH_REGION)
TASKS = ("per_point", "chamfer", "chamfer_object")


def record_frames(episodes: int, stride: int, seed: int) -> dict:
    """Clouds (F, 1300, 3) m, object masks (F, 1300), object position / quaternion, palm position and distance,
    object and episode index of every recorded frame."""
    expert = ExpertPolicy.load(shipped_expert_dir("shadow"))
    objects = list(expert.meta.objects)
    rng = np.random.default_rng(seed)
    out = {k: [] for k in ("cloud", "mask", "pos", "quat", "palm_pos", "palm_distance", "object", "episode")}
    for oi, name in enumerate(objects):
        env = TelecatchEnv(hand="shadow", object=get_object(name), config=headless_config(), point_cloud=False,
                           render_mode=None)
        camera = DepthCamera(env.idx, N_POINTS)
        for ep in range(episodes):
            actor = ExpertActor(expert, env, expert_slot(expert, name), len(objects))

            def act(obs, step, actor=actor, ep=ep, oi=oi):
                if step % stride == 0:
                    points, geoms = camera.cast(env.model, env.data)
                    if not len(points):
                        raise RuntimeError("an empty cloud: the camera saw nothing")
                    keep = resample_index(len(points), N_POINTS, rng)  # the env's resample, as indices
                    state = obs["environment_state"]
                    out["cloud"].append(points[keep].astype(np.float32))
                    out["mask"].append(env.idx.object_geom_mask[geoms[keep]])
                    out["pos"].append(state[0:3].copy())
                    out["quat"].append(state[3:7].copy())
                    out["palm_pos"].append(state[13:16].copy())
                    out["palm_distance"].append(float(np.linalg.norm(state[0:3] - state[13:16])))
                    out["object"].append(oi)
                    out["episode"].append(oi * 1000 + ep)
                return actor(obs, step)

            run_episode(env, 20_000_000 + 1000 * oi + ep, act)
        env.close()
        print(f"{name}: {sum(o == oi for o in out['object'])} frames", flush=True)
    frames = {k: np.stack(v) if k in ("cloud", "mask", "pos", "quat", "palm_pos") else np.array(v) for k, v in out.items()}
    frames["objects"] = objects
    return frames


def cached_frames(args) -> dict:
    """record_frames, or its saved copy in ``args.cache`` (same settings)."""
    path = None if args.cache is None else Path(args.cache) / f"frames_e{args.episodes}_s{args.stride}_{args.seed}.npz"
    if path is not None and path.exists():
        z = np.load(path)
        return {**{k: z[k] for k in z.files if k != "objects"}, "objects": z["objects"].tolist()}
    frames = record_frames(args.episodes, args.stride, args.seed)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **frames)
    return frames


def normalised(cloud: torch.Tensor) -> torch.Tensor:
    """Metres -> [-1, 1] per axis over the catch region (the normalised cloud units of BENCHMARKS "Session 8")."""
    return (cloud - LO) / (HI - LO) * 2 - 1


def probe_frames(frames: dict, fit_fraction: float = 0.7) -> ProbeFrames:
    """feature_probe's split: per object the first 70% of the episodes fit (their last 30% choose penalties)."""
    label_of = {int(e): int(o) for e, o in zip(frames["episode"], frames["object"])}
    fit_eps = _fit_episodes(label_of, fit_fraction)
    inner_eps = fit_eps - _fit_episodes({e: o for e, o in label_of.items() if e in fit_eps}, fit_fraction)
    return ProbeFrames(clouds=torch.as_tensor(frames["cloud"]), position=frames["pos"].astype(np.float64),
                       rotation=lp.rotation_matrices(frames["quat"].astype(np.float64)),
                       category=frames["object"], fit=np.isin(frames["episode"], sorted(fit_eps)),
                       inner=np.isin(frames["episode"], sorted(inner_eps)), objects=frames["objects"])


def subset(pf: ProbeFrames, rows: np.ndarray) -> ProbeFrames:
    return ProbeFrames(clouds=pf.clouds[rows], position=pf.position[rows], rotation=pf.rotation[rows],
                       category=pf.category[rows], fit=pf.fit[rows], inner=pf.inner[rows], objects=pf.objects)


def make_encoder(task: str, seed: int) -> U3REncoder:
    torch.manual_seed(seed)
    return U3REncoder(dims=(32, 256), noise_std=0.01, n_heads=4, recon_hidden=128, recon_points=128,
                      reconstruction="per_point" if task in ("per_point", "random") else "chamfer")


def train(task: str, clouds: torch.Tensor, masks: torch.Tensor, steps: int, batch: int, seed: int) -> tuple:
    """The encoder after `steps` Adam steps (lr 1e-3) of `task` on random 256-point views; (encoder, losses)."""
    enc = make_encoder(task, seed)
    opt = torch.optim.Adam(enc.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(seed)
    losses = []
    enc.train()
    for step in range(steps):
        rows = torch.randint(0, len(clouds), (batch,), generator=gen)
        index = random_point_indices(batch, N_POINTS, VIEW)                                    # (B, 256)
        view, mask = gather_points(clouds[rows], index), torch.gather(masks[rows], 1, index)    # (B, 256, 3), (B, 256)
        out = enc(view, with_recon=True)
        if task == "chamfer_object":
            per_cloud = masked_chamfer_distance(out.recon, view, mask)
            loss = per_cloud[mask.any(-1)].mean()
        else:
            loss = enc.recon_loss(view, out.recon, out.recon_index).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
        if step % 500 == 0 or step == steps - 1:
            print(f"  {task} step {step}: loss {np.mean(losses[-100:]):.5f}", flush=True)
    return enc.eval(), losses


@torch.no_grad()
def features(enc: U3REncoder, clouds: torch.Tensor, batch: int = 512, code: str = "global_feature") -> np.ndarray:
    """f^g (``code="global_feature"``, what conditions the policy) or the attended code z (``"z"``, what the
    reconstruction decoder reads) of the inference view, eval mode (no perturbation)."""
    index = strided_point_indices(N_POINTS, VIEW)       # the inference view
    return np.concatenate([getattr(enc(clouds[i:i + batch].index_select(1, index), with_recon=code == "z"), code)
                           .double().numpy() for i in range(0, len(clouds), batch)])


def object_only_views(clouds: torch.Tensor, view_mask: torch.Tensor) -> torch.Tensor:
    """Diagnostic input: each inference view reduced to its object points, repeated cyclically to 256 points
    (a view without one keeps its own points). (F, 256, 3)."""
    view = clouds.index_select(1, strided_point_indices(N_POINTS, VIEW))
    out = view.clone()
    for f in range(len(view)):
        idx = torch.nonzero(view_mask[f]).flatten()
        if len(idx):
            out[f] = view[f, idx[torch.arange(VIEW) % len(idx)]]
    return out


def shape_descriptor(clouds: torch.Tensor, view_mask: torch.Tensor) -> np.ndarray:
    """Diagnostic, no learning: per view, the object points' covariance eigenvalues (sorted), their extents
    along the principal axes and their count. (F, 7)."""
    view = clouds.index_select(1, strided_point_indices(N_POINTS, VIEW)).double()
    rows = []
    for f in range(len(view)):
        pts = view[f][view_mask[f]]
        if len(pts) < 4:
            rows.append(np.zeros(7))
            continue
        centred = pts - pts.mean(0)
        evals, evecs = torch.linalg.eigh(centred.T @ centred / len(pts))
        extent = (centred @ evecs).abs().max(0).values
        rows.append(np.concatenate([evals.numpy(), extent.numpy(), [len(pts)]]))
    return np.array(rows)


@torch.no_grad()
def _object_only_features(enc: U3REncoder, clouds: torch.Tensor, view_mask: torch.Tensor) -> np.ndarray:
    views = object_only_views(clouds, view_mask)                  # already the 256-point view
    return np.concatenate([enc(views[i:i + 512]).global_feature.double().numpy() for i in range(0, len(views), 512)])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--stride", type=int, default=2)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/session15_pointclouds")
    ap.add_argument("--cache", default=None, help="a folder for the recorded frames (reused when present)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    t0 = time.time()
    frames = cached_frames(args)
    pf = probe_frames(frames)
    clouds_m = torch.as_tensor(frames["cloud"])
    clouds = normalised(clouds_m)
    masks = torch.as_tensor(frames["mask"])
    view_mask = masks.index_select(1, strided_point_indices(N_POINTS, VIEW))
    visible = view_mask.any(-1).numpy()
    near = frames["palm_distance"] < 0.15
    report = {"args": vars(args), "objects": frames["objects"], "frames": int(len(clouds)),
              "fit_frames": int(pf.fit.sum()), "score_frames": int((~pf.fit).sum()),
              "object_point_share": float(masks.float().mean()), "view_object_points_mean": float(view_mask.sum(-1).float().mean()),
              "visible_share": float(visible.mean()), "near_share": float(near.mean()), "rows": {}}
    print({k: v for k, v in report.items() if k != "rows"}, flush=True)
    fit_rows = torch.as_tensor(np.flatnonzero(pf.fit))
    encoders = {"random": make_encoder("random", args.seed).eval()}
    for task in TASKS:
        enc, losses = train(task, clouds[fit_rows], masks[fit_rows], args.steps, args.batch, args.seed)
        encoders[task] = enc
        report.setdefault("final_loss", {})[task] = float(np.mean(losses[-200:]))
    cfg = ProbeConfig(seed=args.seed)
    for label, enc in encoders.items():
        f = features(enc, clouds)
        report["rows"][label] = {"all": probe_scores(f, pf, cfg), "near": probe_scores(f[near], subset(pf, near), cfg),
                                 "visible": probe_scores(f[visible], subset(pf, visible), cfg)}
        print(label, {k: round(v["category_accuracy"], 3) for k, v in report["rows"][label].items()}, flush=True)
    diagnostics = {f"{task}: z (the decoder's input, not f^g)": features(encoders[task], clouds, code="z")
                   for task in TASKS}
    diagnostics["random encoder on the object's points only (input oracle)"] = _object_only_features(
        encoders["random"], clouds, view_mask)
    diagnostics["object points' covariance spectrum, extents, count (no learning)"] = shape_descriptor(clouds, view_mask)
    for label, f in diagnostics.items():
        report["rows"][label] = {"all": probe_scores(f, pf, cfg), "near": probe_scores(f[near], subset(pf, near), cfg),
                                 "visible": probe_scores(f[visible], subset(pf, visible), cfg)}
        print(label, {k: round(v["category_accuracy"], 3) for k, v in report["rows"][label].items()}, flush=True)
    from lerobot_telecatch.policies.runtime import load_policy
    shipped = load_policy("dp_u3r_shadow_beta", field="policy")
    f = global_features(shipped.policy, shipped.preprocessor, clouds_m, 256)
    report["rows"]["shipped dp_u3r_shadow_beta (joint, per_point)"] = {
        "all": probe_scores(f, pf, cfg), "near": probe_scores(f[near], subset(pf, near), cfg),
        "visible": probe_scores(f[visible], subset(pf, visible), cfg)}
    report["seconds"] = round(time.time() - t0, 1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(report, indent=1))
    (out / "results.md").write_text(markdown(report))
    print(markdown(report))


def markdown(report: dict) -> str:
    lines = [f"{report['frames']} frames ({report['fit_frames']} fitting / {report['score_frames']} scored), "
             f"{len(report['objects'])} objects (category chance ~{100 / len(report['objects']):.0f}%); object points: "
             f"{100 * report['object_point_share']:.1f}% of the cloud, {report['view_object_points_mean']:.1f} of the "
             f"256-point view on average; object in the view on {100 * report['visible_share']:.0f}% of frames, within "
             f"15 cm of the palm on {100 * report['near_share']:.0f}%.", "",
             "| encoder (trained alone on) | final loss | category acc. all / near / visible | position R^2 (RMSE mm) "
             "| rotation R^2 (median deg) |", "|---|---|---|---|---|"]
    for label, r in report["rows"].items():
        a = r["all"]
        loss = report.get("final_loss", {}).get(label)
        lines.append(f"| {label} | {'-' if loss is None else f'{loss:.4f}'} | "
                     + " / ".join(f"{100 * r[k]['category_accuracy']:.1f}%" for k in ("all", "near", "visible"))
                     + f" | {a['position_r2']:.3f} ({a['position_rmse_mm']:.1f}) | {a['rotation_r2']:.3f} "
                     f"({a['rotation_median_deg']:.0f}) |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
