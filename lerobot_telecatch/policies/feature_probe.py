"""``telecatch probe``: what a point-cloud encoder's global feature knows (issue 14), by frozen linear probes.

For each policy (a ``dp_u3r`` / ``dp3`` ``pretrained_model`` folder or a shipped name) and, with
``random_encoder``, a randomly initialised copy of each encoder type: the global feature of every sampled
validation frame (the policy's own cloud normalisation and ``encoder_points`` view, eval mode, i.e. the
feature the diffusion model is conditioned on), then linear probes fitted on part of the validation episodes
and scored on the others (split by episode, per object, so no episode is in both):

- category: multinomial logistic regression -> accuracy over the objects of the dataset;
- position: ridge regression to the object centre (m) -> R^2 and RMSE (mm);
- orientation: ridge regression to the object's rotation matrix (9 values, free of the quaternion's sign)
  -> R^2, and the median angle (deg) between the true rotation and the projection of the prediction onto SO(3).

Each probe's L2 penalty is chosen from ``L2_GRID`` on an inner split of the fitting episodes (the same
per-object rule), then the probe is refitted on all fitting frames: every encoder gets its best penalty.

Targets come from the dataset's privileged ``observation.environment_state`` (object position and quaternion)
and each episode's task (category), so give a ``privileged`` dataset: a ``tracked`` one records the same
episodes and clouds (same collection seed) but not the orientation. Writes ``probe.json`` and ``probe.md``.

    telecatch probe --policies='{DP-U3R: dp_u3r_shadow, DP3: outputs/dp3/checkpoints/last/pretrained_model}' \
        --dataset_root=datasets/telecatch_shadow --dataset_repo_id=local/telecatch_shadow
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..core.keys import OBS_ENV_STATE, OBS_POINT_CLOUD
from . import linear_probe as lp
from .eval_mse import SPLIT_COLUMN, object_label
from .runtime import load_policy

OBJECT_POS, OBJECT_QUAT = slice(0, 3), slice(3, 7)  # in the privileged environment state (ENV_STATE_NAMES)
L2_GRID = (1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1000.0)


@dataclass
class ProbeConfig:
    policies: dict[str, str] = field(default_factory=dict)  # label -> pretrained_model folder or shipped name
    random_encoder: bool = True      # also probe a freshly initialised encoder of each policy type
    dataset_root: str = ""           # a privileged dataset (targets: object pose, task)
    dataset_repo_id: str = "local/telecatch_shadow"
    split: int = 1                   # episode_split of the frames probed (1 = val)
    frame_stride: int = 2            # every k-th frame of each episode
    fit_fraction: float = 0.7        # per object, this share of the episodes fits the probes; the rest scores
    batch_size: int = 256
    seed: int = 0
    out_dir: str = "outputs/probe"


@dataclass
class ProbeFrames:
    clouds: torch.Tensor       # (F, N, 3) metres
    position: np.ndarray       # (F, 3) m
    rotation: np.ndarray       # (F, 9)
    category: np.ndarray       # (F,) object index into ``objects``
    fit: np.ndarray            # (F,) True for the frames of fitting episodes
    inner: np.ndarray          # (F,) True for the fitting frames that choose the penalty (inner validation)
    objects: list[str]
    palm: np.ndarray | None = None  # (F, 3) m, the palm's position (what a ``cloud_frame=palm`` encoder centres on)


def load_frames(cfg: ProbeConfig) -> ProbeFrames:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(cfg.dataset_repo_id, root=cfg.dataset_root)
    table = ds.hf_dataset.data
    names = ds.meta.features[OBS_ENV_STATE]["names"]
    if names is None or names[:7] != ["object_pos_x", "object_pos_y", "object_pos_z", "object_quat_w",
                                      "object_quat_x", "object_quat_y", "object_quat_z"]:
        raise ValueError(f"dataset_root={cfg.dataset_root}: {OBS_ENV_STATE} is not the privileged state (names "
                         f"{names and names[:3]}...); give the privileged dataset of the same collection")
    ep = table.column("episode_index").to_numpy()
    frame = table.column("frame_index").to_numpy()
    rows = np.flatnonzero((table.column(SPLIT_COLUMN).to_numpy().reshape(-1) == cfg.split)
                          & (frame % cfg.frame_stride == 0))
    if not len(rows):
        raise ValueError(f"dataset_root={cfg.dataset_root}: no frame with {SPLIT_COLUMN} == {cfg.split}")
    tasks = ds.meta.episodes["tasks"]
    label_of = {e: object_label(tasks[e][0]) for e in sorted(set(ep[rows].tolist()))}
    objects = sorted(set(label_of.values()))
    fit_eps = _fit_episodes(label_of, cfg.fit_fraction)  # then the fitting episodes split again (inner)
    inner_eps = fit_eps - _fit_episodes({e: n for e, n in label_of.items() if e in fit_eps}, cfg.fit_fraction)
    sub = ds.hf_dataset.select(rows.tolist()).with_format("numpy", columns=[OBS_POINT_CLOUD, OBS_ENV_STATE])
    clouds = torch.as_tensor(np.stack(sub[OBS_POINT_CLOUD]), dtype=torch.float32)     # (F, N, 3)
    state = np.stack(sub[OBS_ENV_STATE]).astype(np.float64)                               # (F, 31)
    palm = names.index("palm_pos_x")
    return ProbeFrames(clouds=clouds, position=state[:, OBJECT_POS],
                       rotation=lp.rotation_matrices(state[:, OBJECT_QUAT]), palm=state[:, palm:palm + 3],
                       category=np.array([objects.index(label_of[e]) for e in ep[rows]]),
                       fit=np.isin(ep[rows], sorted(fit_eps)), inner=np.isin(ep[rows], sorted(inner_eps)),
                       objects=objects)


def _fit_episodes(label_of: dict[int, str], fit_fraction: float) -> set[int]:
    """The first ``fit_fraction`` of each object's episodes (at least one left to score)."""
    by_object: dict[str, list[int]] = {}
    for e, name in sorted(label_of.items()):
        by_object.setdefault(name, []).append(e)
    short = {name: len(eps) for name, eps in by_object.items() if len(eps) < 2}
    if short:
        raise ValueError(f"the probed split has too few episodes of {short}: each object needs >= 3 (fit, choose "
                         "the penalty, score); probe a larger split (--split) or collect more episodes")
    chosen = set()
    for eps in by_object.values():
        n_fit = min(max(int(round(fit_fraction * len(eps))), 1), len(eps) - 1)
        chosen.update(eps[:n_fit])
    return chosen


def palm_only_state(policy, palm: np.ndarray) -> torch.Tensor:
    """(B, D) environment states in the policy's layout holding only the palm (B, 3) m (zeros elsewhere: a
    palm-frame encoder reads nothing else of it)."""
    i = policy.diffusion.palm_frame.palm_index
    env = torch.zeros(len(palm), policy.config.env_state_feature.shape[0])
    env[:, i:i + 3] = torch.as_tensor(palm, dtype=torch.float32)
    return env


@torch.no_grad()
def global_features(policy, preprocessor, clouds: torch.Tensor, batch_size: int,
                    palm: np.ndarray | None = None) -> np.ndarray:
    """f^g (F, d) of each cloud as the policy computes it at inference (its normalisation, its encoder view,
    its ``cloud_frame``: a palm-frame encoder gets each frame's ``palm`` (F, 3) m in its own state layout)."""
    model = policy.diffusion
    palm_frame = getattr(model, "palm_frame", None)
    if palm_frame is not None and palm is None:
        raise ValueError("a cloud_frame=palm encoder needs each frame's palm position")
    out = []
    for start in range(0, len(clouds), batch_size):
        obs = {OBS_POINT_CLOUD: clouds[start:start + batch_size]}
        if palm_frame is not None:
            obs[OBS_ENV_STATE] = palm_only_state(policy, palm[start:start + batch_size])
        batch = preprocessor(obs)
        cloud = batch[OBS_POINT_CLOUD].unsqueeze(1)                       # (B, 1, N, 3) normalised
        env_n = batch[OBS_ENV_STATE].unsqueeze(1) if palm_frame is not None else None   # (B, 1, D)
        out.append(model.encode_point_cloud(cloud, env_state=env_n).global_feature[:, 0].double().numpy())
    return np.concatenate(out)


def _best_l2(score_of) -> float:
    """The grid penalty with the highest inner-validation score (the smaller one on a tie)."""
    scores = [score_of(l2) for l2 in L2_GRID]
    return L2_GRID[int(np.argmax(scores))]


def probe_scores(features: np.ndarray, frames: ProbeFrames, cfg: ProbeConfig) -> dict:
    fit, score = frames.fit, ~frames.fit
    inner_fit, inner = fit & ~frames.inner, frames.inner
    x = lp.Standardiser.fit(features[fit])(features)
    n_cls, y = len(frames.objects), frames.category

    def category(l2, rows_fit, rows_score):
        w, b = lp.logistic_fit(x[rows_fit], y[rows_fit], n_cls, l2, seed=cfg.seed)
        return lp.logistic_accuracy(w, b, x[rows_score], y[rows_score])

    def ridge(target, l2, rows_fit, rows_score):
        return lp.ridge_predict(lp.ridge_fit(x[rows_fit], target[rows_fit], l2), x[rows_score])

    l2_cat = _best_l2(lambda l2: category(l2, inner_fit, inner))
    out = {"category_accuracy": category(l2_cat, fit, score), "category_l2": l2_cat}
    for name, target in (("position", frames.position), ("rotation", frames.rotation)):
        l2 = _best_l2(lambda l2, t=target: lp.r2_score(t[inner], ridge(t, l2, inner_fit, inner)))
        pred = ridge(target, l2, fit, score)
        out[f"{name}_r2"], out[f"{name}_l2"] = lp.r2_score(target[score], pred), l2
    pos_err = ridge(frames.position, out["position_l2"], fit, score) - frames.position[score]
    out["position_rmse_mm"] = float(1000 * np.sqrt((pos_err ** 2).sum(1).mean()))
    rot_pred = ridge(frames.rotation, out["rotation_l2"], fit, score)
    out["rotation_median_deg"] = float(np.median(lp.rotation_angle_error_deg(frames.rotation[score], rot_pred)))
    return out


def _random_copy(policy, seed: int):
    """The policy with its point encoder re-initialised (same type and sizes, seeded)."""
    import copy

    torch.manual_seed(seed)
    fresh = copy.deepcopy(policy)
    fresh.diffusion.pc_encoder = type(policy).make_encoder(policy.config)
    fresh.diffusion.pc_encoder.eval()
    return fresh


def run(cfg: ProbeConfig) -> int:
    if not cfg.policies:
        raise ValueError("give --policies='{LABEL: pretrained_model folder or shipped name, ...}'")
    if not cfg.dataset_root:
        raise ValueError("give --dataset_root (a privileged LeRobotDataset with an episode_split column)")
    frames = load_frames(cfg)
    chance = float(np.bincount(frames.category[~frames.fit]).max() / (~frames.fit).sum())
    report = {"dataset_root": cfg.dataset_root, "split": cfg.split, "objects": frames.objects,
              "frames": {"fit": int(frames.fit.sum()), "score": int((~frames.fit).sum())},
              "category_chance": chance, "config": {k: v for k, v in vars(cfg).items() if k != "policies"},
              "rows": {}}
    randoms: dict[str, tuple] = {}
    for label, path in cfg.policies.items():
        loaded = load_policy(path, field="policies")
        report["rows"][label] = {"path": str(path), "type": loaded.policy.config.type,
                                 **probe_scores(global_features(loaded.policy, loaded.preprocessor, frames.clouds,
                                                                cfg.batch_size, frames.palm), frames, cfg)}
        print(f"{label}: {report['rows'][label]}", flush=True)
        randoms.setdefault(loaded.policy.config.type, (loaded, label))
    if cfg.random_encoder:
        for kind, (loaded, label) in randoms.items():
            fresh = _random_copy(loaded.policy, cfg.seed)
            row = f"random {kind} encoder"
            report["rows"][row] = {"path": f"re-initialised encoder of {label}", "type": kind,
                                   **probe_scores(global_features(fresh, loaded.preprocessor, frames.clouds,
                                                                  cfg.batch_size, frames.palm), frames, cfg)}
            print(f"{row}: {report['rows'][row]}", flush=True)
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "probe.json").write_text(json.dumps(report, indent=2))
    (out / "probe.md").write_text(markdown_table(report))
    print(markdown_table(report))
    print(f"wrote {out / 'probe.json'} and {out / 'probe.md'}")
    return 0


def markdown_table(report: dict) -> str:
    n = report["frames"]
    lines = [f"Linear probes on frozen global features: {len(report['objects'])} objects, {n['fit']} fitting / "
             f"{n['score']} scored validation frames (episodes split per object); category chance "
             f"{100 * report['category_chance']:.1f}%.", "",
             "| encoder | type | category acc. | position R^2 | position RMSE (mm) | rotation R^2 "
             "| rotation median err. (deg) |",
             "|---|---|---|---|---|---|---|"]
    for label, r in report["rows"].items():
        lines.append(f"| {label} | {r['type']} | {100 * r['category_accuracy']:.1f}% | {r['position_r2']:.3f} | "
                     f"{r['position_rmse_mm']:.1f} | {r['rotation_r2']:.3f} | {r['rotation_median_deg']:.1f} |")
    return "\n".join(lines) + "\n"
