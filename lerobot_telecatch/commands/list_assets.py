"""``telecatch list [--json]``: the hands (joints, actuators, action size), objects (split, mass, size) and
the shipped checkpoints (experts and policies, with their folders).

``telecatch list --checkpoint=dp_u3r_shadow`` prints only that folder, for
``lerobot-eval --policy.path=$(telecatch list --checkpoint=dp_u3r_shadow) --env.type=telecatch``."""
from __future__ import annotations

import json
from dataclasses import dataclass

from lerobot_env_telecatch.catch_env import make_config
from lerobot_env_telecatch.hands import get_hand, hand_names
from lerobot_env_telecatch.objects import get_object, object_names
from lerobot_env_telecatch.scene import N_BASE, build_scene

from lerobot_telecatch.core.defaults import default_roles
from lerobot_telecatch.core.resources import package_file, shipped_policy_names


@dataclass
class ListConfig:
    json: bool = False
    checkpoint: str | None = None   # print only this shipped checkpoint's folder


def checkpoint_rows() -> list[dict]:
    """The shipped checkpoints: PPO experts (``expert.safetensors``) and LeRobot policies (``config.json``)."""
    rows, policies = [], set(shipped_policy_names())
    for folder in sorted(p for p in package_file("checkpoints").iterdir() if p.is_dir()):
        if (folder / "expert.safetensors").is_file():
            kind = "expert (PPO)"
        elif folder.name in policies:
            kind = f"policy ({json.loads((folder / 'config.json').read_text()).get('type', 'policy')})"
        else:
            continue
        rows.append({"name": folder.name, "kind": kind, "path": str(folder), "default_for": default_roles(folder.name)})
    return rows


def hand_rows() -> list[dict]:
    rows = []
    for name in hand_names():
        model, idx = build_scene(make_config(hand=name, object="ball", point_cloud=False), None)
        rows.append({"name": name, "label": get_hand(name).label, "joints": len(idx.hand_qpos),
                     "actuators": model.nu - N_BASE, "action_dim": model.nu, "state_dim": N_BASE + len(idx.hand_qpos),
                     "actuator_names": idx.actuator_names[N_BASE:]})
    return rows


def object_rows() -> list[dict]:
    rows = []
    for name in object_names():
        obj = get_object(name)
        rows.append({"name": name, "split": obj.split, "label": obj.label, "mass_kg": round(obj.mass, 4),
                     "size_m": round(obj.size_m, 4), "parts": len(obj.parts), "task": obj.task})
    return rows


def run(cfg: ListConfig) -> int:
    if cfg.checkpoint is not None:
        rows = {r["name"]: r["path"] for r in checkpoint_rows()}
        if cfg.checkpoint not in rows:
            raise ValueError(f"`checkpoint`={cfg.checkpoint!r}: no shipped checkpoint of that name; expected "
                             f"one of {sorted(rows)}")
        print(rows[cfg.checkpoint])
        return 0
    hands, objects, checkpoints = hand_rows(), object_rows(), checkpoint_rows()
    if cfg.json:
        print(json.dumps({"hands": hands, "objects": objects, "checkpoints": checkpoints}, indent=2))
        return 0
    print("Hands (action = 6 base targets + hand actuators, normalised to [-1, 1]):")
    print(f"  {'name':<10} {'joints':>6} {'actuators':>9} {'action':>6}  label")
    for h in hands:
        print(f"  {h['name']:<10} {h['joints']:>6} {h['actuators']:>9} {h['action_dim']:>6}  {h['label']}")
    print("\nObjects:")
    print(f"  {'name':<11} {'split':<7} {'mass kg':>7} {'size m':>6} {'parts':>5}")
    for o in objects:
        print(f"  {o['name']:<11} {o['split']:<7} {o['mass_kg']:>7.3f} {o['size_m']:>6.3f} {o['parts']:>5}")
    print("\nShipped checkpoints (telecatch list --checkpoint=NAME prints the folder; * = a hand's default):")
    for c in checkpoints:
        mark = f"* {', '.join(c['default_for'])}" if c["default_for"] else ""
        print(f"  {c['name']:<22} {c['kind']:<18} {mark:<20} {c['path']}")
    return 0
