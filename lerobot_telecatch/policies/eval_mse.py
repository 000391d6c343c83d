"""``telecatch eval-mse``: the paper's Table 2 on the validation split of a dataset, per object (task).

For each policy (any of ``diffusion`` / ``dp3`` / ``dp_u3r`` checkpoints, i.e. ``.../pretrained_model``):
(a) noise-prediction MSE: the noise the UNet's prediction implies (its epsilon, or derived from its x0
    prediction for ``prediction_type=sample``) vs the true noise at seeded timesteps and seeded noise
    (identical draws for every policy), in normalised action space, padded steps masked; also the MSE
    of the UNet's own training target (``target_mse``);
(b) denoised-action MSE: a full DDIM/DDPM sampling from seeded prior noise vs the ground-truth
    actions of the executed steps (n_action_steps from the current frame), in action units.
Writes ``mse.json`` and ``mse.md`` (one row per policy, one column per object) to ``out_dir``.

    telecatch eval-mse --policy_paths='[outputs/dp/checkpoints/last/pretrained_model,...]' \
        --dataset_root=datasets/telecatch_shadow --dataset_repo_id=telecatch/shadow
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..core.keys import ACTION, ACTION_IS_PAD
from .runtime import load_policy

_log = logging.getLogger(__name__)
SPLIT_COLUMN = "episode_split"


@dataclass
class EvalMSEConfig:
    policy_paths: list[str] = field(default_factory=list)   # pretrained_model directories
    dataset_root: str = ""
    dataset_repo_id: str = "telecatch/local"
    split: int = 1                      # episode_split value to evaluate (1 = val)
    max_samples_per_object: int = 256   # evenly spaced frames per object (0 = all)
    batch_size: int = 32
    n_noise_draws: int = 2              # (timestep, noise) draws per sample for (a)
    seed: int = 0
    device: str = "cpu"
    out_dir: str = "outputs/eval_mse"


# ---------------------------------------------------------------------------------------------------
# Dataset side
# ---------------------------------------------------------------------------------------------------
def split_episodes_by_task(root: str | Path, repo_id: str, split: int) -> dict[str, list[int]]:
    """{task: [episode indices]} of the episodes whose ``episode_split`` equals ``split``."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(repo_id, root=root)
    table = ds.hf_dataset.data
    if SPLIT_COLUMN not in table.column_names:
        raise ValueError(f"dataset {root} has no `{SPLIT_COLUMN}` column (0 = train, 1 = val); "
                         "collect it with `telecatch collect`")
    ep = np.asarray(table.column("episode_index").to_numpy())
    sp = np.asarray(table.column(SPLIT_COLUMN).to_numpy())
    chosen = sorted(set(ep[sp == split].tolist()))
    if not chosen:
        raise ValueError(f"dataset {root} has no episode with {SPLIT_COLUMN} == {split}")
    tasks = ds.meta.episodes["tasks"]
    by_task: dict[str, list[int]] = {}
    for e in chosen:
        by_task.setdefault(tasks[e][0] if tasks[e] else "", []).append(e)
    return dict(sorted(by_task.items()))


def object_label(task: str) -> str:
    """The object's registry name for a dataset task text ("catch the falling toy truck" -> "truck")."""
    from lerobot_env_telecatch.objects import get_object, object_names

    for name in object_names():
        if get_object(name).task == task:
            return name
    return task.removeprefix("catch the falling ").strip() or task


def sample_indices(n: int, max_samples: int) -> list[int]:
    if max_samples <= 0 or n <= max_samples:
        return list(range(n))
    return np.linspace(0, n - 1, max_samples).round().astype(int).tolist()


# ---------------------------------------------------------------------------------------------------
# Policy side
# ---------------------------------------------------------------------------------------------------
def _masked_mse(pred: torch.Tensor, target: torch.Tensor, is_pad: torch.Tensor | None) -> tuple[float, int]:
    """Sum of squared errors over valid (B, T) steps, mean over the action dim -> (sum, count)."""
    err = (pred - target).pow(2).mean(-1)  # (B, T)
    valid = torch.ones_like(err, dtype=torch.bool) if is_pad is None else ~is_pad
    return float(err[valid].sum()), int(valid.sum())


@torch.no_grad()
def batch_errors(policy, post, batch: dict, gen: torch.Generator, n_noise_draws: int) -> dict[str, tuple[float, int]]:
    """(a) noise MSE and (b) denoised-action MSE sums for one preprocessed batch."""
    model = policy.diffusion
    cfg = policy.config
    actions = batch[ACTION]                                  # (B, horizon, A), normalised
    is_pad = batch.get(ACTION_IS_PAD)
    b = actions.shape[0]
    global_cond = model._prepare_global_conditioning(batch)  # (B, G)
    sums = {"noise_mse": [0.0, 0], "target_mse": [0.0, 0]}
    for _ in range(n_noise_draws):
        t = torch.randint(0, model.noise_scheduler.config.num_train_timesteps, (b,), generator=gen)
        eps = torch.randn(actions.shape, generator=gen)
        noisy = model.noise_scheduler.add_noise(actions, eps, t)
        pred = model.unet(noisy, t, global_cond=global_cond)
        target = eps if cfg.prediction_type == "epsilon" else actions
        for key, (a, ref) in {"noise_mse": (implied_noise(model.noise_scheduler, noisy, pred, t, cfg.prediction_type), eps),
                              "target_mse": (pred, target)}.items():
            s, n = _masked_mse(a, ref, is_pad)
            sums[key][0] += s
            sums[key][1] += n
    prior = torch.randn(actions.shape, generator=gen)
    sample = model.conditional_sample(b, global_cond=global_cond, noise=prior)  # (B, horizon, A)
    start, end = cfg.n_obs_steps - 1, cfg.n_obs_steps - 1 + cfg.n_action_steps
    pred_actions = post(sample[:, start:end])
    true_actions = post(actions[:, start:end])
    act = _masked_mse(pred_actions, true_actions, None if is_pad is None else is_pad[:, start:end])
    return {"noise_mse": tuple(sums["noise_mse"]), "target_mse": tuple(sums["target_mse"]), "action_mse": act}


def implied_noise(scheduler, noisy: torch.Tensor, pred: torch.Tensor, t: torch.Tensor, prediction_type: str) -> torch.Tensor:
    """The noise estimate a prediction implies (Table 2's metric for either parameterisation):
    epsilon as predicted, or from a sample (x0) prediction: (x_t - sqrt(abar_t) x0^) / sqrt(1 - abar_t)."""
    if prediction_type == "epsilon":
        return pred
    abar = scheduler.alphas_cumprod.to(pred.device)[t].view(-1, *([1] * (pred.dim() - 1)))
    return (noisy - abar.sqrt() * pred) / (1 - abar).sqrt()


def evaluate_policy(path: str | Path, cfg: EvalMSEConfig, episodes_by_task: dict[str, list[int]]) -> dict:
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    lp = load_policy(path, cfg.device)
    policy, pre, post = lp.policy, lp.preprocessor, lp.postprocessor
    meta = LeRobotDatasetMetadata(cfg.dataset_repo_id, root=cfg.dataset_root)
    results = {}
    for task_i, (task, episodes) in enumerate(episodes_by_task.items()):
        ds = LeRobotDataset(cfg.dataset_repo_id, root=cfg.dataset_root, episodes=episodes,
                            delta_timestamps=resolve_delta_timestamps(policy.config, meta))
        idx = sample_indices(len(ds), cfg.max_samples_per_object)
        loader = torch.utils.data.DataLoader(torch.utils.data.Subset(ds, idx), batch_size=cfg.batch_size,
                                             shuffle=False)
        sums = {"noise_mse": [0.0, 0], "target_mse": [0.0, 0], "action_mse": [0.0, 0]}
        for batch_i, raw in enumerate(loader):
            gen = torch.Generator().manual_seed(cfg.seed * 1_000_003 + task_i * 10_007 + batch_i)
            errs = batch_errors(policy, post, pre(raw), gen, cfg.n_noise_draws)
            for k, (s, n) in errs.items():
                sums[k][0] += s
                sums[k][1] += n
        results[object_label(task)] = {k: s / max(n, 1) for k, (s, n) in sums.items()} | {"n_samples": len(idx)}
    return {"type": policy.config.type, "path": str(path), "per_object": results,
            "n_params": sum(p.numel() for p in policy.parameters()),
            "down_dims": list(getattr(policy.config, "down_dims", []) or []),
            "prediction_type": policy.config.prediction_type,
            "mean": {k: float(np.mean([r[k] for r in results.values()])) for k in ("noise_mse", "target_mse",
                                                                                    "action_mse")}}


# ---------------------------------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------------------------------
_POLICY_LABELS = {"diffusion": "DP", "dp3": "DP3", "dp_u3r": "DP-U3R"}


def markdown_table(report: dict) -> str:
    objects = list(next(iter(report["policies"].values()))["per_object"])
    lines = []
    for metric, title in (("noise_mse", "(a) noise-prediction MSE (normalised actions, seeded timesteps)"),
                          ("target_mse", "(a') MSE of the UNet's training target (noise or clean chunk)"),
                          ("action_mse", "(b) denoised-action MSE (action units, executed steps)")):
        lines += [f"**{title}**", "", "| policy | UNet | params | " + " | ".join(objects) + " | mean |",
                  "|---" * (len(objects) + 4) + "|"]
        for name, res in report["policies"].items():
            cells = [f"{res['per_object'][o].get(metric, float('nan')):.4f}" for o in objects]
            size = f"{tuple(res.get('down_dims', []))} | {res.get('n_params', 0) / 1e6:.2f}M"
            lines.append(f"| {name} | {size} | " + " | ".join(cells) + f" | {res['mean'].get(metric, float('nan')):.4f} |")
        lines.append("")
    return "\n".join(lines)


def run(cfg: EvalMSEConfig) -> int:
    if not cfg.policy_paths:
        raise ValueError("give at least one --policy_paths entry (a .../pretrained_model directory)")
    if not cfg.dataset_root:
        raise ValueError("give --dataset_root (a LeRobotDataset with an episode_split column)")
    episodes_by_task = split_episodes_by_task(cfg.dataset_root, cfg.dataset_repo_id, cfg.split)
    report = {"dataset_root": str(cfg.dataset_root), "split": cfg.split, "seed": cfg.seed,
              "episodes": {object_label(t): e for t, e in episodes_by_task.items()}, "policies": {}}
    for path in cfg.policy_paths:
        res = evaluate_policy(path, cfg, episodes_by_task)
        name = _POLICY_LABELS.get(res["type"], res["type"])
        if name in report["policies"]:
            name = f"{name} ({Path(path).parent.parent.parent.name or path})"
        report["policies"][name] = res
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "mse.json").write_text(json.dumps(report, indent=2))
    table = markdown_table(report)
    (out / "mse.md").write_text(table)
    print(table)
    print(f"wrote {out / 'mse.json'} and {out / 'mse.md'}")
    return 0
