"""ShadowHand: the OpenAI ShadowHand MJCF shipped inside the `gymnasium-robotics` wheel (MIT).

24 joints (2 wrist + 22 finger, distal joints coupled to the middle ones by tendons) and 20 position
actuators. Collision geoms are primitives (capsules and boxes), so contacts are cheap. Nothing is
downloaded: the XML and meshes are read from the installed wheel.
"""
from __future__ import annotations

import importlib.util
import os

import mujoco

from .base import HandModel, register_hand


def _assets_dir() -> str:
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(
            "the ShadowHand model ships in the 'gymnasium-robotics' package: pip install gymnasium-robotics"
        )
    return os.path.join(spec.submodule_search_locations[0], "envs", "assets")


def build_shadow_spec() -> mujoco.MjSpec:
    root = _assets_dir()
    hand_dir = os.path.join(root, "hand")
    xml = f"""<mujoco model="shadow_hand">
  <compiler angle="radian" coordinate="local" meshdir="{root}/stls/hand" texturedir="{root}/textures"/>
  <include file="{hand_dir}/shared.xml"/>
  <asset><include file="{hand_dir}/shared_asset.xml"/></asset>
  <worldbody><include file="{hand_dir}/robot.xml"/></worldbody>
</mujoco>"""
    spec = mujoco.MjSpec.from_string(xml)
    mount = spec.body("robot0:hand mount")
    mount.pos = [0.0, 0.0, 0.0]
    mount.quat = [1.0, 0.0, 0.0, 0.0]
    mount.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT  # drop the XML's euler
    for attr in ("nuser_jnt", "nuser_site", "nuser_tendon", "nuser_actuator", "nuser_sensor", "njmax", "nconmax"):
        setattr(spec, attr, -1)  # let the scene decide; avoids attach-conflict warnings
    palm = spec.body("robot0:palm")
    # Palm surface centre: the palm collision box is 11 mm thick about y = 0; the palm faces -y.
    palm.add_site(name="palm", pos=[0.011, -0.012, 0.045], size=[0.006, 0, 0], group=3)
    tips = {"thumb": "robot0:thdistal", "index": "robot0:ffdistal", "middle": "robot0:mfdistal",
            "ring": "robot0:rfdistal", "little": "robot0:lfdistal"}
    for finger, body in tips.items():
        tip_z = 0.026 if finger != "thumb" else 0.0275
        spec.body(body).add_site(name=f"{finger}_tip", pos=[0, 0, tip_z], size=[0.004, 0, 0], group=3)
    return spec


# Hand frame: fingers along +z, palm normal along -y.  Wanted in the base frame: fingers along +x,
# palm normal along +z.  Columns of R are the images of the hand axes: x_h -> -y, y_h -> -z, z_h -> +x.
# That rotation is the quaternion (0.5, -0.5, 0.5, -0.5).
SHADOW = register_hand(
    HandModel(
        name="shadow",
        label="ShadowHand (OpenAI model from gymnasium-robotics): 24 joints, 20 actuators",
        build_spec=build_shadow_spec,
        root_body="robot0:hand mount",
        palm_site="palm",
        fingertip_sites=("thumb_tip", "index_tip", "middle_tip", "ring_tip", "little_tip"),
        mount_quat=(0.5, -0.5, 0.5, -0.5),
        # the palm sits ~0.34 m from the mount along the forearm: shift back so the palm is near the base origin
        mount_pos=(-0.33, 0.0, 0.0),
        collision_groups=(4,),
        licence="MIT (gymnasium-robotics); model originally by OpenAI / Shadow Robot Company",
    )
)
