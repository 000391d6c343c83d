"""Which shipped checkpoint a hand uses when a command names none: one table, read by every stage.

Roles:
- ``expert``: the PPO expert ``telecatch collect``, ``eval-expert``, ``demo`` and the pipeline run when no
  ``--checkpoint`` is given (``lerobot_telecatch.expert.checkpoint.shipped_expert_dir``);
- ``policy``: the DP-U3R the pipeline's shipped-policy rows evaluate (``pipeline.stages.shipped_policies``).

The synthetic operators do not read this table: each profile names the expert its skill comes from
(``expert_checkpoint`` in ``configs/operators/*.json``), so changing a default here never changes an operator.

Since session 11 the default experts are the bounded (Beta) ones and the ShadowHand policy is the DP-U3R
trained on its expert's data (BENCHMARKS.md, "Session 11"); every other shipped checkpoint stays loadable
by its name.
"""
from __future__ import annotations

ROLES = {"expert": "expert", "policy": "dp_u3r"}   # role -> the name prefix of a hand without an entry
DEFAULT_CHECKPOINTS: dict[str, dict[str, str]] = {
    "shadow": {"expert": "expert_shadow_beta", "policy": "dp_u3r_shadow_beta"},
    "linker16": {"expert": "expert_linker16_beta", "policy": "dp_u3r_linker16_beta"},
}


def default_checkpoint(hand: str, role: str) -> str:
    """The name of the shipped checkpoint (``lerobot_telecatch/checkpoints/<name>``) ``hand`` uses for ``role``;
    for a hand without an entry the conventional ``<prefix>_<hand>`` (nothing ships under it: the caller's
    missing-checkpoint error or fallback applies, e.g. ``expert_linker20``)."""
    if role not in ROLES:
        raise ValueError(f"`role`={role!r}: expected one of {list(ROLES)}")
    return DEFAULT_CHECKPOINTS.get(hand, {}).get(role, f"{ROLES[role]}_{hand}")


def default_roles(name: str) -> list[str]:
    """``["shadow expert", ...]``: where the checkpoint ``name`` is a default (for ``telecatch list``)."""
    return [f"{hand} {role}" for hand, roles in DEFAULT_CHECKPOINTS.items()
            for role, default in roles.items() if default == name]


__all__ = ["DEFAULT_CHECKPOINTS", "ROLES", "default_checkpoint", "default_roles"]
