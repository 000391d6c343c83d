"""``telecatch list [--json]``: the hands (joints, actuators, action size) and objects (split, mass, size)."""
from __future__ import annotations

import json
from dataclasses import dataclass

from lerobot_env_telecatch.catch_env import make_config
from lerobot_env_telecatch.hands import get_hand, hand_names
from lerobot_env_telecatch.objects import get_object, object_names
from lerobot_env_telecatch.scene import N_BASE, build_scene


@dataclass
class ListConfig:
    json: bool = False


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
    hands, objects = hand_rows(), object_rows()
    if cfg.json:
        print(json.dumps({"hands": hands, "objects": objects}, indent=2))
        return 0
    print("Hands (action = 6 base targets + hand actuators, normalised to [-1, 1]):")
    print(f"  {'name':<10} {'joints':>6} {'actuators':>9} {'action':>6}  label")
    for h in hands:
        print(f"  {h['name']:<10} {h['joints']:>6} {h['actuators']:>9} {h['action_dim']:>6}  {h['label']}")
    print("\nObjects:")
    print(f"  {'name':<11} {'split':<7} {'mass kg':>7} {'size m':>6} {'parts':>5}")
    for o in objects:
        print(f"  {o['name']:<11} {o['split']:<7} {o['mass_kg']:>7.3f} {o['size_m']:>6.3f} {o['parts']:>5}")
    return 0
