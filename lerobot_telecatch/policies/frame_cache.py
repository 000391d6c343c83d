"""Inference: the encoder feature f^g of recent frames, so a frame still in the n_obs_steps window is
encoded once (``cache_frame_features`` on the point-cloud policies)."""
from __future__ import annotations

import torch
from torch import Tensor, nn

from .param_watch import ParameterWatch


class FrameFeatureCache:
    """f^g of the last ``size`` distinct (B, N, 3) frames, keyed by content (``torch.equal``, ~3 us for a
    1300-point frame) and invalidated when an encoder parameter changes (version counter, identity)."""

    def __init__(self, encoder: nn.Module, size: int):
        self.encoder, self.size = encoder, max(int(size), 1)
        self.entries: list[tuple[Tensor, Tensor]] = []  # (frame clone, feature), newest last
        self._watch = ParameterWatch(encoder)

    def _check_weights(self) -> None:
        if self._watch.changed():
            self._watch.mark()
            self.entries = []

    def _lookup(self, frame: Tensor) -> Tensor | None:
        for cached, feature in reversed(self.entries):
            if cached.shape == frame.shape and cached.dtype == frame.dtype and torch.equal(cached, frame):
                return feature
        return None

    def features(self, cloud: Tensor, encode) -> Tensor:
        """(B, T, N, 3) -> (B, T, d); ``encode`` maps (B, T', N, 3) -> (B, T', d) for the frames not cached."""
        self._check_weights()
        n_steps = cloud.shape[1]
        feats: list[Tensor | None] = [None] * n_steps
        misses: list[int] = []
        for t in range(n_steps):
            frame = cloud[:, t]
            feats[t] = self._lookup(frame)
            if feats[t] is None:
                dup = next((u for u in misses if torch.equal(cloud[:, u], frame)), None)
                if dup is None:
                    misses.append(t)
                else:
                    feats[t] = dup  # filled below
        if misses:
            new = encode(cloud[:, misses])                       # (B, len(misses), d)
            for i, t in enumerate(misses):
                feats[t] = new[:, i]
                self.entries.append((cloud[:, t].clone(), new[:, i]))
            self.entries = self.entries[-self.size:]
        feats = [feats[f] if isinstance(f, int) else f for f in feats]
        return torch.stack(feats, dim=1)
