"""Multi-GPU PPO through rsl-rl's own torchrun support (``torch.distributed``, one process per GPU).

rsl-rl reads ``WORLD_SIZE`` / ``RANK`` / ``LOCAL_RANK`` (set by ``torchrun``), all-reduces the gradients
and requires the device ``cuda:<LOCAL_RANK>``. Here: which device each process uses, a different env
seed per rank (so the ranks collect different experience), and only rank 0 evaluates, exports and
writes files.

    torchrun --nproc_per_node=4 -m lerobot_telecatch.cli train-rl --config_path=configs/expert/shadow.json \
        --device=cuda
"""
from __future__ import annotations

import os
from dataclasses import dataclass

RANK_SEED_STRIDE = 1000


@dataclass(frozen=True)
class ProcessGroup:
    world_size: int = 1
    rank: int = 0
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def env_seed(self, seed: int) -> int:
        return seed + RANK_SEED_STRIDE * self.rank


def process_group_from_env(environ=os.environ) -> ProcessGroup:
    return ProcessGroup(world_size=int(environ.get("WORLD_SIZE", "1")), rank=int(environ.get("RANK", "0")),
                        local_rank=int(environ.get("LOCAL_RANK", "0")))


def resolve_device(requested: str, group: ProcessGroup) -> str:
    """``cpu`` | ``cuda`` | ``auto``; under torchrun with several processes always ``cuda:<LOCAL_RANK>``."""
    import torch

    if requested not in ("cpu", "cuda", "auto") and not requested.startswith("cuda:"):
        raise ValueError(f"device={requested!r}; expected cpu, cuda, cuda:<n> or auto")
    if group.world_size > 1:
        if not torch.cuda.is_available():
            raise RuntimeError(f"WORLD_SIZE={group.world_size}: multi-process PPO needs one CUDA device per "
                               "process (rsl-rl uses NCCL); run a single process on this machine")
        return f"cuda:{group.local_rank}"
    if requested == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return requested
