"""What the denoising hook (``denoise_hook.py``) reads from a policy batch: the operator's reference and its
validity, the object's dynamics and its motion relative to the palm, as plain Python rows (the hook's
per-element bookkeeping runs on ``tolist()`` values: see ``DAIMHandle.build_context``)."""
from __future__ import annotations

import math

import torch
from torch import Tensor

from ..core.keys import OBJECT_RELATIVE_KEY, TELEOP_ACTION_KEY, TELEOP_VALID_KEY


def rows(x, n_rows: int) -> list[list[float]]:
    """A batch entry (tensor on any device, array or list) as n_rows Python lists (the trailing dims flattened)."""
    return torch.as_tensor(x).reshape(n_rows, -1).tolist()


def relative_rows(batch: dict, n_rows: int, mixer: str) -> list[list[float]]:
    """B x 4 ``object_relative`` of the newest observation (of a (B, 4) or stacked (B, T, 4) entry): object-palm
    distance (m), the object's velocity in the palm's frame (m/s). One clear error naming ``mixer`` without it."""
    if OBJECT_RELATIVE_KEY not in batch:
        raise KeyError(f"the {mixer!r} mixer needs the object's motion relative to the palm under "
                       f"{OBJECT_RELATIVE_KEY!r} (operator_env.OperatorWrapper adds it)")
    return [row[-4:] for row in rows(batch[OBJECT_RELATIVE_KEY], n_rows)]


def batch_size(batch: dict) -> int:
    """B of a batch, read from its ``object_relative`` entry ((B, 4) or (B, T, 4); one row when unbatched)."""
    x = batch.get(OBJECT_RELATIVE_KEY)
    shape = () if x is None else torch.as_tensor(x).shape
    return int(shape[0]) if len(shape) >= 2 else 1


def reference(batch: dict) -> tuple[Tensor, list[bool]]:
    """The batch's teleop reference (B, A) float32 (zeros where unusable, on the device it came on) and which
    elements have a usable one (finite and flagged valid)."""
    ref = torch.as_tensor(batch[TELEOP_ACTION_KEY])
    if ref.ndim == 3:  # (B, n_obs_steps, A): the newest
        ref = ref[:, -1]
    ref = ref.to(torch.float32)
    valid = [all(map(math.isfinite, row)) for row in ref.tolist()]
    if TELEOP_VALID_KEY in batch:
        valid = [v and row[-1] > 0.5 for v, row in zip(valid, rows(batch[TELEOP_VALID_KEY], len(valid)))]
    if not all(valid):
        ref = torch.where(torch.tensor(valid, device=ref.device)[:, None], ref, 0.0)
    return ref, valid


def batch_validity(batch: dict) -> list[bool] | None:
    return reference(batch)[1] if TELEOP_ACTION_KEY in batch else None
