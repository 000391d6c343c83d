"""Whether a module's parameters changed since a cache was built from them (inference caches: the packed
UNet, the folded point-MLP weights, the frame-feature cache).

A parameter counts as changed when it was replaced (``module.weight = ...``, ``load_state_dict`` with
``assign``), modified in place (its ``_version`` counter moved: optimiser steps, ``mul_``) or moved to
other storage (``.data = ...``, ``.to(device)``). ``module.parameters()`` is not walked on every check
(~0.2 ms for a UNet here): the entries recorded at ``mark`` are compared, stopping at the first change.
"""
from __future__ import annotations

from torch import nn


class ParameterWatch:
    def __init__(self, module: nn.Module):
        self.module = module
        self._entries: list | None = None  # (owner's _parameters dict, name, tensor, _version, data_ptr)

    def changed(self) -> bool:
        """True until ``mark`` is called, then whenever a parameter changed since."""
        if self._entries is None:
            return True
        for params, name, p, version, ptr in self._entries:
            if params.get(name) is not p or p._version != version or p.data_ptr() != ptr:
                return True
        return False

    def mark(self) -> None:
        """Record the current parameters (call after rebuilding the cache from them)."""
        self._entries = [(m._parameters, n, p, p._version, p.data_ptr()) for m in self.module.modules()
                         for n, p in m._parameters.items() if p is not None]
