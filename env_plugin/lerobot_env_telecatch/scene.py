"""Builds the MuJoCo model of one catching scene: floor, hand on a 6-DoF base, one free object.

The hand is attached palm-up to a position-controlled base (3 slides + 3 hinges) so it can move
under the object. Everything hand-specific comes from the ``HandModel``; the rest of the env only
uses the ``SceneIndex`` built here.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .config import CatchConfig
from .hands import HandModel, get_hand
from .objects.base import ObjectModel

HAND_PREFIX = "hand/"
BASE_POS = np.array([0.0, 0.0, 0.5])  # base origin in the world (m); the palm sits about here
# name, joint type, axis, range (m or rad), kp, kv, force limit
BASE_JOINTS = (
    ("base_x", "slide", (1, 0, 0), (-0.15, 0.15), 3000.0, 250.0, 300.0),
    ("base_y", "slide", (0, 1, 0), (-0.15, 0.15), 3000.0, 250.0, 300.0),
    ("base_z", "slide", (0, 0, 1), (-0.12, 0.12), 3000.0, 250.0, 300.0),
    ("base_roll", "hinge", (1, 0, 0), (-0.6, 0.6), 300.0, 25.0, 100.0),
    ("base_pitch", "hinge", (0, 1, 0), (-0.6, 0.6), 300.0, 25.0, 100.0),
    ("base_yaw", "hinge", (0, 0, 1), (-0.6, 0.6), 300.0, 25.0, 100.0),
)
N_BASE = len(BASE_JOINTS)
OBJECT_GEOM_GROUP = 2


@dataclass
class SceneIndex:
    """Addresses into MjModel/MjData arrays, resolved once per model."""

    hand: HandModel
    obj: ObjectModel
    base_qpos: np.ndarray        # (6,) qpos addresses of the base joints
    base_dof: np.ndarray         # (6,)
    hand_joint_ids: np.ndarray   # (J,) joint ids of the hand (excluding the base)
    hand_qpos: np.ndarray        # (J,) qpos addresses
    hand_dof: np.ndarray         # (J,)
    joint_names: list[str]       # (6 + J,) base then hand joint names
    actuator_names: list[str]    # (6 + A,) base then hand actuators: the action layout
    ctrl_low: np.ndarray         # (6 + A,)
    ctrl_high: np.ndarray        # (6 + A,)
    object_body: int
    object_qpos: int             # address of the 7 free-joint qpos (pos, quat)
    object_dof: int              # address of the 6 free-joint dofs (linvel, angvel)
    object_geoms: np.ndarray     # geom ids of the object
    object_geom_mask: np.ndarray  # (ngeom,) bool: geom belongs to the object
    hand_geom_mask: np.ndarray   # (ngeom,) bool: geom belongs to the hand (or the base)
    floor_geom: int
    palm_site: int
    fingertip_sites: np.ndarray  # (5,)
    hand_bodies: np.ndarray      # body ids of the base + hand (for mass randomisation)
    cloud_geomgroup: np.ndarray  # (6,) uint8 groups seen by the depth camera


def _add_base(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    base = spec.worldbody.add_body(name="base", pos=BASE_POS.tolist(), gravcomp=1.0)
    base.add_geom(name="base_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.02, 0, 0],
                  contype=0, conaffinity=0, group=3, mass=0.5)
    for name, kind, axis, rng, kp, kv, force in BASE_JOINTS:
        jtype = mujoco.mjtJoint.mjJNT_SLIDE if kind == "slide" else mujoco.mjtJoint.mjJNT_HINGE
        # The servo's velocity gain is joint damping, which the Euler integrator treats implicitly
        # (an actuator kv is explicit and made the light hinges chatter).
        base.add_joint(name=name, type=jtype, axis=list(axis), range=list(rng), limited=True,
                       damping=1.0 + kv, armature=0.01)
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp)
        act.ctrlrange = list(rng)
        act.ctrllimited = True
        act.forcerange = [-force, force]
        act.forcelimited = True
    return base


def _add_scene_decor(spec: mujoco.MjSpec) -> None:
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.75, 0.82, 0.9], rgb2=[0.25, 0.3, 0.38], width=256, height=256)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.32, 0.36, 0.4], rgb2=[0.26, 0.29, 0.33], width=256, height=256)
    grid = spec.add_material(name="grid", texrepeat=[8, 8], reflectance=0.05)
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1.5, 1.5, 0.05],
                            material="grid", contype=1, conaffinity=1, group=0)
    spec.worldbody.add_light(name="key", pos=[0.3, -0.6, 1.6], dir=[-0.2, 0.4, -1.0],
                             diffuse=[0.8, 0.8, 0.8], castshadow=False)
    spec.worldbody.add_light(name="fill", pos=[-0.5, 0.5, 1.5], dir=[0.3, -0.3, -1.0],
                             diffuse=[0.4, 0.4, 0.4], castshadow=False)
    # "front": the video camera, looking at the catch region from the front-right, slightly above
    spec.worldbody.add_camera(name="front", pos=[0.42, -0.5, 0.82], xyaxes=[0.766, 0.643, 0, -0.28, 0.333, 0.9])


ARENA_BYTES = 1 << 20  # per-MjData arena (contacts, constraints, stack); the hand XML asks for 15 MB


def _strip_visual_meshes(spec: mujoco.MjSpec) -> None:
    """Delete mesh geoms that cannot collide (contype = conaffinity = 0) and meshes left unused."""
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH and geom.contype == 0 and geom.conaffinity == 0:
            spec.delete(geom)
    used = {g.meshname for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH}
    for mesh in list(spec.meshes):
        if mesh.name not in used:
            spec.delete(mesh)


def build_spec(hand: HandModel, obj: ObjectModel, cfg: CatchConfig) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # BASE_JOINTS ranges are radians (an MjSpec defaults to degrees)
    spec.memory = ARENA_BYTES
    spec.modelname = f"telecatch_{hand.name}_{obj.name}"
    spec.option.timestep = cfg.physics_dt
    # Euler (joint damping implicit): implicitfast drops gyroscopic terms and let thin, fast-spinning
    # objects (cookie, eraser, showerhead) gain energy and blow up in contact with the hand.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.impratio = 10.0  # MjSpec.attach does not carry the child's impratio
    spec.visual.global_.offwidth = max(640, cfg.render_width)
    spec.visual.global_.offheight = max(480, cfg.render_height)
    _add_scene_decor(spec)
    base = _add_base(spec)
    frame = base.add_frame(pos=list(hand.mount_pos), quat=list(hand.mount_quat))
    hand_spec = hand.build_spec()
    frame.attach_body(hand_spec.body(hand.root_body), HAND_PREFIX, "")
    for body in base.find_all(mujoco.mjtObj.mjOBJ_BODY):
        body.gravcomp = 1.0  # the base controller holds the arm; fingers do not sag
    body = spec.worldbody.add_body(name="object", pos=[0.0, 0.0, 1.0])
    body.add_freejoint(name="object_free")
    for name in obj.add_to(spec, body):
        geom = spec.geom(name)
        geom.margin = 0.0  # MuJoCo 4: contacts are active within margin, reported out to margin + gap
        geom.gap = cfg.success.contact_distance  # near-contacts reported, no force
    if not cfg.visual_meshes:
        _strip_visual_meshes(spec)
    return spec


def _ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names) -> np.ndarray:
    return np.array([mujoco.mj_name2id(model, kind, n) for n in names], dtype=np.int64)


def index_scene(model: mujoco.MjModel, hand: HandModel, obj: ObjectModel) -> SceneIndex:
    jnt = mujoco.mjtObj.mjOBJ_JOINT
    base_ids = _ids(model, jnt, [b[0] for b in BASE_JOINTS])
    hand_joint_ids = np.array(
        [j for j in range(model.njnt) if model.joint(j).name.startswith(HAND_PREFIX)], dtype=np.int64)
    act_names = [model.actuator(a).name for a in range(model.nu)]
    base_act = [b[0] for b in BASE_JOINTS]
    hand_act = [n for n in act_names if n.startswith(HAND_PREFIX)]
    if act_names != base_act + hand_act:
        raise RuntimeError(f"unexpected actuator order: {act_names}")
    hand_bodies = [b for b in range(model.nbody) if model.body(b).name.startswith(HAND_PREFIX)]
    base_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    body_set = set(hand_bodies) | {base_body}
    hand_geom_mask = np.array([model.geom_bodyid[g] in body_set for g in range(model.ngeom)])
    object_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    free = mujoco.mj_name2id(model, jnt, "object_free")
    groups = np.zeros(6, dtype=np.uint8)
    groups[OBJECT_GEOM_GROUP] = 1
    for g in hand.collision_groups:
        groups[g] = 1
    ranges = model.actuator_ctrlrange
    if not np.all(model.actuator_ctrllimited):
        raise RuntimeError("every actuator needs a ctrlrange (position servo)")
    return SceneIndex(
        hand=hand, obj=obj,
        base_qpos=model.jnt_qposadr[base_ids], base_dof=model.jnt_dofadr[base_ids],
        hand_joint_ids=hand_joint_ids,
        hand_qpos=model.jnt_qposadr[hand_joint_ids], hand_dof=model.jnt_dofadr[hand_joint_ids],
        joint_names=[b[0] for b in BASE_JOINTS] + [model.joint(j).name[len(HAND_PREFIX):] for j in hand_joint_ids],
        actuator_names=base_act + [n[len(HAND_PREFIX):] for n in hand_act],
        ctrl_low=ranges[:, 0].copy(), ctrl_high=ranges[:, 1].copy(),
        object_body=object_body, object_qpos=int(model.jnt_qposadr[free]), object_dof=int(model.jnt_dofadr[free]),
        object_geoms=np.flatnonzero(model.geom_bodyid == object_body),
        object_geom_mask=model.geom_bodyid == object_body,
        hand_geom_mask=hand_geom_mask,
        floor_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        palm_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, HAND_PREFIX + hand.palm_site),
        fingertip_sites=_ids(model, mujoco.mjtObj.mjOBJ_SITE, [HAND_PREFIX + s for s in hand.fingertip_sites]),
        hand_bodies=np.array(sorted(body_set), dtype=np.int64),
        cloud_geomgroup=groups,
    )


def build_scene(cfg: CatchConfig, obj: ObjectModel | None = None) -> tuple[mujoco.MjModel, SceneIndex]:
    """Compile the scene for ``cfg.hand`` / ``cfg.object`` (or an explicit ``obj``)."""
    hand = get_hand(cfg.hand)
    if obj is None:
        from .objects import get_object

        obj = get_object(cfg.object)
    model = build_spec(hand, obj, cfg).compile()
    _equalise_arm_mass(model)
    return model, index_scene(model, hand, obj)


ARM_MASS = 5.5  # kg (base + hand) moved by the base servos, whatever the hand: ShadowHand with forearm + 0.5 kg base


def _equalise_arm_mass(model: mujoco.MjModel) -> None:
    """Make the base carry ``ARM_MASS`` for every hand, so the base servos respond alike.

    A light hand on the same gains shakes with every bit of action noise; the base body takes the
    difference (at least its own 0.5 kg), its inertia scaled with it.
    """
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    hand = [b for b in range(model.nbody) if model.body(b).name.startswith(HAND_PREFIX)]
    target = max(float(model.body_mass[base]), ARM_MASS - float(model.body_mass[hand].sum()))
    model.body_inertia[base] *= target / model.body_mass[base]
    model.body_mass[base] = target
    mujoco.mj_setConst(model, mujoco.MjData(model))
