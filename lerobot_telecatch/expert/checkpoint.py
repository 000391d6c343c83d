"""The shipped expert format: actor weights + observation normaliser in safetensors, metadata in JSON.

``expert.safetensors`` holds ``obs_mean``/``obs_std`` (obs_dim,) and the MLP's ``mlp.<i>.weight/bias``;
``expert.json`` holds hand, objects, dims, activation and how it was trained (command, config, seed).
``ExpertPolicy`` runs the deterministic actor on the privileged observation: the Gaussian's mean (clipped to
[-1, 1] by ``act``, as the env clips it), or for a ``distribution="beta"`` expert the Beta's mean rescaled to
[-1, 1] (``beta_mean``: the MLP's 2 x A outputs are raw alpha, beta; softplus + 1 as rsl-rl's BetaDistribution).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from torch import nn

ACTIVATIONS = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}
EPS = 1e-2  # rsl-rl's EmpiricalNormalization eps


@dataclass
class ExpertMeta:
    hand: str
    objects: list[str]
    obs_dim: int
    num_actions: int
    hidden_dims: list[int]
    activation: str
    train: dict  # command, config, seed, iterations, wall time, figures
    distribution: str = "gaussian"  # the actor's output distribution (ppo_config.DISTRIBUTIONS)

    @property
    def mlp_outputs(self) -> int:
        """The MLP's output width: A for a Gaussian mean, 2 x A (alpha then beta) for a Beta."""
        return 2 * self.num_actions if self.distribution == "beta" else self.num_actions

    def to_json(self) -> str:
        return json.dumps(self.__dict__, indent=2)


def _build_mlp(obs_dim: int, hidden: list[int], n_out: int, activation: str) -> nn.Sequential:
    layers, width = [], obs_dim
    for h in hidden:
        layers += [nn.Linear(width, h), ACTIVATIONS[activation]()]
        width = h
    layers.append(nn.Linear(width, n_out))
    return nn.Sequential(*layers)


def beta_mean(raw: torch.Tensor) -> torch.Tensor:
    """(B, 2 * A) raw Beta parameters (alpha block, then beta) -> (B, A) the distribution's mean on [-1, 1]."""
    alpha_raw, beta_raw = raw.unflatten(-1, (2, raw.shape[-1] // 2)).unbind(-2)
    alpha = nn.functional.softplus(alpha_raw) + 1.0
    beta = nn.functional.softplus(beta_raw) + 1.0
    return 2.0 * alpha / (alpha + beta) - 1.0


def export_actor(actor, meta: ExpertMeta, out_dir: str | Path) -> Path:
    """Write ``expert.safetensors`` + ``expert.json`` from an rsl-rl ``MLPModel`` actor."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    state = {f"mlp.{k}": v.detach().cpu().float().contiguous() for k, v in actor.mlp.state_dict().items()}
    if actor.obs_normalization:
        state["obs_mean"] = actor.obs_normalizer._mean.detach().cpu().float().reshape(-1).contiguous()
        state["obs_std"] = actor.obs_normalizer._std.detach().cpu().float().reshape(-1).contiguous()
    else:
        state["obs_mean"] = torch.zeros(meta.obs_dim)
        state["obs_std"] = torch.ones(meta.obs_dim) - EPS
    save_file(state, str(out / "expert.safetensors"))
    (out / "expert.json").write_text(meta.to_json())
    return out


class ExpertPolicy(nn.Module):
    """Deterministic expert: normalised observation -> MLP -> action in [-1, 1]."""

    def __init__(self, meta: ExpertMeta, state: dict[str, torch.Tensor]):
        super().__init__()
        self.meta = meta
        self.mlp = _build_mlp(meta.obs_dim, meta.hidden_dims, meta.mlp_outputs, meta.activation)
        self.mlp.load_state_dict({k[len("mlp."):]: v for k, v in state.items() if k.startswith("mlp.")})
        self.register_buffer("obs_mean", state["obs_mean"])
        self.register_buffer("obs_std", state["obs_std"])
        self.eval()

    @classmethod
    def load(cls, path: str | Path) -> "ExpertPolicy":
        path = Path(path)
        folder = path if path.is_dir() else path.parent
        meta_file, weights = folder / "expert.json", folder / "expert.safetensors"
        for f in (meta_file, weights):
            if not f.exists():
                raise FileNotFoundError(f"expert checkpoint file {f} is missing (expected expert.json + "
                                        "expert.safetensors, as written by `telecatch train-rl`)")
        meta = ExpertMeta(**json.loads(meta_file.read_text()))
        return cls(meta, load_file(str(weights)))

    @torch.no_grad()
    def forward(self, obs: torch.Tensor) -> torch.Tensor:  # (B, obs_dim) -> (B, A)
        out = self.mlp((obs - self.obs_mean) / (self.obs_std + EPS))  # (B, A) or (B, 2 * A)
        return beta_mean(out) if self.meta.distribution == "beta" else out

    def act(self, obs: np.ndarray) -> np.ndarray:
        """One or many observations (numpy) -> clipped actions (numpy, float64)."""
        x = torch.as_tensor(np.atleast_2d(obs), dtype=torch.float32)
        out = self.forward(x).clamp(-1.0, 1.0).numpy().astype(np.float64)
        return out[0] if np.ndim(obs) == 1 else out


def shipped_expert_dir(hand: str) -> Path:
    """The folder of the default expert for ``hand`` (package data ``checkpoints/<name>``; the name from
    ``core.defaults``: ``expert_shadow_beta``, ``expert_linker16_beta``)."""
    from ..core.defaults import default_checkpoint
    from ..core.resources import package_file

    return package_file(f"checkpoints/{default_checkpoint(hand, 'expert')}")
