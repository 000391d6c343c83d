"""Map an env-space action reference into a policy's normalised action space (where DAIM blends): LeRobot's
normalisation formulas folded into one affine map, built from a policy's preprocessor stats."""
from __future__ import annotations

from typing import Callable

import torch
from torch import Tensor

from ..core.keys import ACTION as ACTION_KEY


class AffineActionNormalizer:
    """env action -> policy-normalised action as one ``addcmul``: x * scale + offset, (..., A) -> (..., A).

    LeRobot's ``MIN_MAX`` (2 (x - min) / (max - min) - 1) and ``MEAN_STD`` ((x - mean) / (std + eps)) are
    affine; folded into one operator (coefficients in float64) they agree with LeRobot's normaliser to
    float32 round-off. A constant action dimension (max == min, std == 0) maps to LeRobot's value for an
    action at that constant (-1, resp. 0) whatever the reference says, where LeRobot's eps division would
    send any other value to ~1e8."""

    def __init__(self, scale: Tensor, offset: Tensor):
        self.scale, self.offset = scale, offset  # (A,), (A,)

    def __call__(self, x: Tensor) -> Tensor:
        if self.scale.dtype != x.dtype or self.scale.device != x.device:
            self.scale, self.offset = self.scale.to(x), self.offset.to(x)
        return torch.addcmul(self.offset, x, self.scale)


def action_normalizer_from_stats(stats: dict, mode: str, eps: float = 1e-8) -> Callable[[Tensor], Tensor]:
    """env action -> policy-normalised action, LeRobot's formulas (``MIN_MAX``, ``MEAN_STD``, ``IDENTITY``)."""
    mode = str(getattr(mode, "value", mode)).upper()
    if mode == "IDENTITY":
        return lambda x: x
    if mode == "MIN_MAX":
        lo, hi = (torch.as_tensor(stats[k], dtype=torch.float64) for k in ("min", "max"))
        const = hi == lo
        denom = torch.where(const, torch.ones_like(lo), hi - lo)
        scale = torch.where(const, 0.0, 2.0 / denom)
        return AffineActionNormalizer(scale.float(), (-lo * scale - 1.0).float())
    if mode == "MEAN_STD":
        mean, std = (torch.as_tensor(stats[k], dtype=torch.float64) for k in ("mean", "std"))
        scale = torch.where(std == 0, 0.0, 1.0 / (std + eps))
        return AffineActionNormalizer(scale.float(), (-mean * scale).float())
    raise ValueError(f"action normalisation {mode!r} is not supported by the DAIM hook (MIN_MAX, MEAN_STD, IDENTITY)")


def action_normalizer_from_processor(preprocessor) -> Callable[[Tensor], Tensor]:
    """Find the normaliser step of a LeRobot policy preprocessor and reuse its action stats/mode."""
    from lerobot.configs.types import FeatureType

    for step in getattr(preprocessor, "steps", []):
        stats, norm_map = getattr(step, "stats", None), getattr(step, "norm_map", None)
        if stats and norm_map is not None and ACTION_KEY in stats:
            mode = norm_map.get(FeatureType.ACTION, "IDENTITY")
            return action_normalizer_from_stats(stats[ACTION_KEY], mode, getattr(step, "eps", 1e-8))
    raise ValueError("no normaliser with action stats in this preprocessor: pass action_normalizer= explicitly")
