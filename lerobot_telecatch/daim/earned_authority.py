"""What the earned-authority mixers (``guarded``, ``steady``, ``anchored``: ``core.daim_config``) keep from one
control tick to the next, per batch element: the operator's earned weight, ``anchored``'s grasp anchors and
``steady``'s reference filter. ``DAIMHandle`` advances it once a tick (``select_action``) and reads it when it
builds a chunk's mixing context; ``policy.reset()`` starts it again. The math is in ``schedule.py``
(``authority_step``, ``anchored_tick``, ``steady_step``)."""
from __future__ import annotations

from typing import Sequence

import torch
from torch import Tensor

from ..core.daim_config import DAIMConfig
from .schedule import anchored_tick, authority_step, is_secure, lowpass_coefficient, steady_step


class EarnedAuthority:
    def __init__(self) -> None:
        self.weights: list[float] | None = None          # B: the operator's earned weight (None: all 0)
        self.anchors: list[float | None] | None = None   # anchored, B: each grasp's anchor distance (m)
        self.steadied: tuple[Tensor, Tensor, Tensor] | None = None  # steady: the filter's state (steady_step)

    def reset(self) -> None:
        """A new episode: no weight, no anchor, the filter starts at the next reference."""
        self.weights = self.anchors = self.steadied = None

    def earned(self, n_elements: int) -> list[float]:
        """The B earned weights (0 for each element of a new episode or a new batch size)."""
        if self.weights is None or len(self.weights) != n_elements:
            return [0.0] * n_elements
        return self.weights

    def tick(self, cfg: DAIMConfig, ref: Tensor, valid: list[bool], relative: Sequence[Sequence[float]]) -> list[float]:
        """One control tick: ``ref`` (B, A) the reference in the env's action space, ``valid`` (B) whether it is
        usable, ``relative`` B x 4 the object's distance from the palm (m) and velocity in its frame (m/s).
        Secure = a usable reference and ``is_secure`` (``anchored``: and within the anchor's margin)."""
        weights = self.earned(len(valid))
        if cfg.mixer == "anchored":
            anchors = self.anchors if self.anchors is not None and len(self.anchors) == len(valid) else [None] * len(valid)
            ticks = [anchored_tick(w, a, r, cfg, v) for w, a, r, v in zip(weights, anchors, relative, valid)]
            self.weights, self.anchors = [t[0] for t in ticks], [t[1] for t in ticks]
        else:
            self.weights = [authority_step(w, v and is_secure(r, cfg), cfg) for w, v, r in zip(weights, valid, relative)]
        if cfg.mixer == "steady":
            self.steadied = steady_step(self.steadied, ref, valid, lowpass_coefficient(cfg.steady_cutoff_hz, cfg.control_hz))
        return self.weights

    def steadied_reference(self, ref: Tensor, valid: list[bool]) -> Tensor:
        """``steady``: the filtered reference (B, A) where there is one for this batch, else ``ref``."""
        if self.steadied is None or self.steadied[1].shape != ref.shape:
            return ref
        return torch.where(torch.tensor(valid, device=ref.device)[:, None], self.steadied[1].to(ref), ref)
