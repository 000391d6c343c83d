"""A parametric LinkerHand-class five-finger hand, built in code from primitives (MIT, this project).

No LinkerHand model ships in any package we can use, so this is *not* the vendor's model: it is an
honest stand-in with LinkerHand-L20-like kinematics and adult-hand scale, authored from capsules and
boxes with ``mujoco.MjSpec`` (no XML, no meshes). Two variants are registered:

* ``linker16``: 16 position actuators. Index/middle/ring/little: MCP abduction, MCP flexion, PIP
  flexion (3 each); the DIP joint is passive and coupled to the PIP by a joint equality
  (``q_dip = 0.75 * q_pip``). Thumb: CMC rotation, CMC abduction, MCP flexion, IP flexion (4).
  20 hinge joints in total (16 actuated + 4 coupled DIPs).
* ``linker20``: the same 20 hinge joints, every one of them actuated (the DIPs get their own
  servos, no equality) -> 20 actuators.

Hand frame (the root body's frame): fingers point along +z, the palm faces -y, the thumb is on the
+x side (a right hand). This is the ShadowHand entry's convention, so the same ``mount_quat`` turns
it palm-up with the fingers along world +x and the thumb on world -y.

Its dimensions, masses and servos are in ``linker_parts.py``; units: metres, kilograms, radians.
"""
from __future__ import annotations

import math

import mujoco

from .base import FINGER_NAMES, HandModel, register_hand
from .linker_parts import (
    ABDUCTION_AXIS, CUP_ANGLES, DIP_FLEXION, DIP_PER_PIP, FLEXION_AXIS, GEOM_FRICTION, HAND_CONAFFINITY,
    HAND_CONTYPE, LINK_RGBA, LONG_FINGERS, LongFinger, MCP_ABDUCTION, MCP_FLEXION, PAD_MASS, PAIR_FRICTION,
    PALM_HALF_SIZE, PALM_MASS, PALM_OFFSET_IN_ROOT, PALM_PADS, PALM_RGBA, PALM_SITE_POS, PINCH_PAIRS,
    PIP_FLEXION, Phalanx, SITE_GROUP, ServoJoint, THUMB_CMC_ABDUCTION, THUMB_CMC_POS, THUMB_CMC_ROTATION,
    THUMB_DISTAL, THUMB_IP_FLEXION, THUMB_MCP_FLEXION, THUMB_METACARPAL, THUMB_PROXIMAL, THUMB_REST_TILT,
    TIP_RGBA, VISIBLE_GROUP, WRIST_HALF_SIZE, WRIST_MASS,
)

PREFIX = "linker:"
SUPPORTED_DOF = (16, 20)


# --- small helpers ----------------------------------------------------------------------------
def _name(local: str) -> str:
    return PREFIX + local


def _quat_about_y(angle: float) -> list[float]:
    """Unit quaternion (w, x, y, z) for a rotation of `angle` rad about +y."""
    return [math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0]


def _add_link_capsule(body: mujoco.MjsBody, link: Phalanx, geom_name: str, rgba, is_tip: bool) -> None:
    """A capsule from the body origin along +z whose rounded end reaches z = link.length."""
    shaft_end = link.length - link.radius if is_tip else link.length
    body.add_geom(
        name=geom_name,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0.0, 0.0, 0.0, 0.0, 0.0, shaft_end],
        size=[link.radius, 0.0, 0.0],
        mass=link.mass,
        contype=HAND_CONTYPE,
        conaffinity=HAND_CONAFFINITY,
        condim=4 if is_tip else 3,
        friction=list(GEOM_FRICTION),
        group=VISIBLE_GROUP,
        rgba=list(rgba),
    )


def _add_hinge(body: mujoco.MjsBody, joint_name: str, axis, servo: ServoJoint) -> None:
    body.add_joint(
        name=joint_name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=list(axis),
        range=[servo.lower, servo.upper],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=servo.damping,
        armature=servo.armature,
    )


def _add_position_servo(spec: mujoco.MjSpec, joint_name: str, servo: ServoJoint) -> None:
    """A `<position>`-style actuator: force = kp * (ctrl - q) - kv * qdot, clamped to max_torque."""
    actuator = spec.add_actuator(name=joint_name, target=joint_name)
    actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
    actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    actuator.gainprm[0] = servo.kp
    actuator.biasprm[0:3] = [0.0, -servo.kp, -servo.kv]
    actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.ctrlrange = [servo.lower, servo.upper]
    actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.forcerange = [-servo.max_torque, servo.max_torque]


def _couple_joints(spec: mujoco.MjSpec, follower: str, leader: str, ratio: float) -> None:
    """Joint equality q_follower = ratio * q_leader (a stiff, slightly soft coupling)."""
    coupling = spec.add_equality(name=follower + "_coupling", type=mujoco.mjtEq.mjEQ_JOINT)
    coupling.objtype = mujoco.mjtObj.mjOBJ_JOINT
    coupling.name1 = follower
    coupling.name2 = leader
    coupling.data[0:5] = [0.0, ratio, 0.0, 0.0, 0.0]
    coupling.solref = [0.01, 1.0]


def _add_tip_site(body: mujoco.MjsBody, finger: str, tip_z: float) -> None:
    body.add_site(name=f"{finger}_tip", pos=[0.0, 0.0, tip_z], size=[0.004, 0.0, 0.0], group=SITE_GROUP)


# --- hand parts -------------------------------------------------------------------------------
def _add_wrist_and_palm(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """Root wrist block plus the palm body (a box and three pad capsules); returns the palm body."""
    root = spec.worldbody.add_body(name=_name("root"))
    root.add_geom(
        name=_name("wrist"), type=mujoco.mjtGeom.mjGEOM_BOX, size=list(WRIST_HALF_SIZE),
        pos=[0.0, 0.0, WRIST_HALF_SIZE[2]], mass=WRIST_MASS, contype=HAND_CONTYPE,
        conaffinity=HAND_CONAFFINITY, friction=list(GEOM_FRICTION), group=VISIBLE_GROUP,
        rgba=list(PALM_RGBA),
    )
    palm = root.add_body(name=_name("palm"), pos=list(PALM_OFFSET_IN_ROOT))
    palm.add_geom(
        name=_name("palm_box"), type=mujoco.mjtGeom.mjGEOM_BOX, size=list(PALM_HALF_SIZE),
        pos=[0.0, 0.0, PALM_HALF_SIZE[2]], mass=PALM_MASS, contype=HAND_CONTYPE,
        conaffinity=HAND_CONAFFINITY, friction=list(GEOM_FRICTION), group=VISIBLE_GROUP,
        rgba=list(PALM_RGBA),
    )
    for pad_name, pad in PALM_PADS.items():
        palm.add_geom(
            name=_name(pad_name), type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[pad.radius, 0.0, 0.0],
            fromto=pad.fromto(), mass=PAD_MASS, contype=HAND_CONTYPE,
            conaffinity=HAND_CONAFFINITY, friction=list(GEOM_FRICTION), group=VISIBLE_GROUP,
            rgba=list(PALM_RGBA),
        )
    palm.add_site(name="palm", pos=list(PALM_SITE_POS), size=[0.006, 0.0, 0.0], group=SITE_GROUP)
    return palm


def _add_long_finger(spec: mujoco.MjSpec, palm: mujoco.MjsBody, finger: LongFinger,
                     actuate_dip: bool) -> list[tuple[str, ServoJoint]]:
    """Proximal/middle/distal chain of one finger; returns its actuated (joint name, servo) list."""
    abd, mcp, pip, dip = (_name(f"{finger.name}_{j}") for j in ("mcp_abd", "mcp_flex", "pip", "dip"))
    proximal = palm.add_body(name=_name(f"{finger.name}_proximal"), pos=list(finger.mcp_pos))
    _add_hinge(proximal, abd, ABDUCTION_AXIS, MCP_ABDUCTION)
    _add_hinge(proximal, mcp, FLEXION_AXIS, MCP_FLEXION)
    _add_link_capsule(proximal, finger.proximal, _name(f"{finger.name}_proximal"), LINK_RGBA, False)

    middle = proximal.add_body(name=_name(f"{finger.name}_middle"), pos=[0.0, 0.0, finger.proximal.length])
    _add_hinge(middle, pip, FLEXION_AXIS, PIP_FLEXION)
    _add_link_capsule(middle, finger.middle, _name(f"{finger.name}_middle"), LINK_RGBA, False)

    distal = middle.add_body(name=_name(f"{finger.name}_distal"), pos=[0.0, 0.0, finger.middle.length])
    _add_hinge(distal, dip, FLEXION_AXIS, DIP_FLEXION)
    _add_link_capsule(distal, finger.distal, _name(f"{finger.name}_distal"), TIP_RGBA, True)
    _add_tip_site(distal, finger.name, finger.distal.length)

    actuated = [(abd, MCP_ABDUCTION), (mcp, MCP_FLEXION), (pip, PIP_FLEXION)]
    if actuate_dip:
        actuated.append((dip, DIP_FLEXION))
    else:
        _couple_joints(spec, follower=dip, leader=pip, ratio=DIP_PER_PIP)
    return actuated


def _add_thumb(palm: mujoco.MjsBody) -> list[tuple[str, ServoJoint]]:
    """Thumb chain (CMC rotation + abduction, MCP, IP); returns its (joint name, servo) list.

    CMC rotation turns about the palm's -z axis through the CMC (swinging an abducted thumb from the
    palm plane over the palm, i.e. opposition); CMC abduction then swings it about the palm normal
    from alongside the index (0) out toward +x.
    """
    rot, abd, mcp, ip = (_name(f"thumb_{j}") for j in ("cmc_rot", "cmc_abd", "mcp", "ip"))
    metacarpal = palm.add_body(name=_name("thumb_metacarpal"), pos=list(THUMB_CMC_POS),
                               quat=_quat_about_y(THUMB_REST_TILT))
    palm_minus_z_in_body = (math.sin(THUMB_REST_TILT), 0.0, -math.cos(THUMB_REST_TILT))
    _add_hinge(metacarpal, rot, palm_minus_z_in_body, THUMB_CMC_ROTATION)
    _add_hinge(metacarpal, abd, ABDUCTION_AXIS, THUMB_CMC_ABDUCTION)
    _add_link_capsule(metacarpal, THUMB_METACARPAL, _name("thumb_metacarpal"), LINK_RGBA, False)

    proximal = metacarpal.add_body(name=_name("thumb_proximal"), pos=[0.0, 0.0, THUMB_METACARPAL.length])
    _add_hinge(proximal, mcp, FLEXION_AXIS, THUMB_MCP_FLEXION)
    _add_link_capsule(proximal, THUMB_PROXIMAL, _name("thumb_proximal"), LINK_RGBA, False)

    distal = proximal.add_body(name=_name("thumb_distal"), pos=[0.0, 0.0, THUMB_PROXIMAL.length])
    _add_hinge(distal, ip, FLEXION_AXIS, THUMB_IP_FLEXION)
    _add_link_capsule(distal, THUMB_DISTAL, _name("thumb_distal"), TIP_RGBA, True)
    _add_tip_site(distal, "thumb", THUMB_DISTAL.length)
    return [(rot, THUMB_CMC_ROTATION), (abd, THUMB_CMC_ABDUCTION),
            (mcp, THUMB_MCP_FLEXION), (ip, THUMB_IP_FLEXION)]


def _add_pinch_pairs(spec: mujoco.MjSpec) -> None:
    """Explicit thumb-distal vs finger-distal contacts (hand geoms otherwise ignore each other)."""
    for first, second in PINCH_PAIRS:
        spec.add_pair(
            name=_name(f"pinch_{first}_{second}"),
            geomname1=_name(f"{first}_distal"),
            geomname2=_name(f"{second}_distal"),
            condim=4,
            friction=list(PAIR_FRICTION),
        )


def _new_hand_spec(dof: int) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = f"linker{dof}"
    spec.compiler.degree = False   # every angle in this file is in radians
    # Options (timestep, integrator, ...) are left at their defaults: the scene owns them, and a
    # non-default child option only triggers attach-conflict warnings.
    return spec


def build_linker_spec(dof: int) -> mujoco.MjSpec:
    """Fresh spec of the parametric hand alone: one top-level body ``linker:root``.

    dof: 16 (coupled DIPs, 16 actuators) or 20 (independent DIPs, 20 actuators). Actuators are
    position servos in FINGER_NAMES order (thumb, index, middle, ring, little), each named like its
    joint; their ``ctrlrange`` equals the joint range (rad).
    """
    if dof not in SUPPORTED_DOF:
        raise ValueError(f"LinkerHand-class hand: dof must be one of {SUPPORTED_DOF}, got {dof}")
    spec = _new_hand_spec(dof)
    palm = _add_wrist_and_palm(spec)
    actuated = _add_thumb(palm)
    for finger in LONG_FINGERS:
        actuated += _add_long_finger(spec, palm, finger, actuate_dip=(dof == 20))
    for joint_name, servo in actuated:
        _add_position_servo(spec, joint_name, servo)
    _add_pinch_pairs(spec)
    return spec


def actuated_joints(dof: int) -> list[tuple[str, ServoJoint]]:
    """(joint name, servo) per actuator, in actuator order, without building a spec."""
    names = [("thumb_cmc_rot", THUMB_CMC_ROTATION), ("thumb_cmc_abd", THUMB_CMC_ABDUCTION),
             ("thumb_mcp", THUMB_MCP_FLEXION), ("thumb_ip", THUMB_IP_FLEXION)]
    for finger in LONG_FINGERS:
        names += [(f"{finger.name}_mcp_abd", MCP_ABDUCTION), (f"{finger.name}_mcp_flex", MCP_FLEXION),
                  (f"{finger.name}_pip", PIP_FLEXION)]
        if dof == 20:
            names.append((f"{finger.name}_dip", DIP_FLEXION))
    return [(_name(local), servo) for local, servo in names]


def _cup_pose(dof: int) -> tuple[float, ...]:
    """CUP_ANGLES as normalised actuator targets in [-1, 1] (0 = mid-range), actuator order."""
    targets = []
    for joint_name, servo in actuated_joints(dof):
        local = joint_name[len(PREFIX):]
        kind = local if local.startswith("thumb_") else local.split("_", 1)[1]
        mid, half_span = 0.5 * (servo.upper + servo.lower), 0.5 * (servo.upper - servo.lower)
        targets.append(round((CUP_ANGLES[kind] - mid) / half_span, 4))
    return tuple(targets)


def _hand_mass() -> float:
    """Total hand mass, kg (the sum of the geom masses above)."""
    fingers = sum(p.mass for f in LONG_FINGERS for p in (f.proximal, f.middle, f.distal))
    thumb = THUMB_METACARPAL.mass + THUMB_PROXIMAL.mass + THUMB_DISTAL.mass
    return WRIST_MASS + PALM_MASS + PAD_MASS * len(PALM_PADS) + fingers + thumb


# Hand frame: fingers +z, palm normal -y, thumb +x. Wanted in the base frame: fingers +x, palm
# normal +z, thumb -y, i.e. x_h -> -y, y_h -> -z, z_h -> +x: the quaternion (0.5, -0.5, 0.5, -0.5).
MOUNT_QUAT = (0.5, -0.5, 0.5, -0.5)
# The palm site is at (0, -0.0125, 0.08) in the root frame, i.e. (0.08, 0, 0.0125) after the mount
# rotation: shift the root back by that much so the palm site lands on the base origin.
MOUNT_POS = (-(PALM_OFFSET_IN_ROOT[2] + PALM_SITE_POS[2]), 0.0, PALM_SITE_POS[1])
FINGERTIP_SITES = tuple(f"{finger}_tip" for finger in FINGER_NAMES)
JOINTS_PER_VARIANT = 20   # hinge joints in both variants (linker16: 4 of them are coupled DIPs)


def _register(dof: int) -> HandModel:
    coupled = "DIPs coupled to PIPs by joint equalities (q_dip = 0.75 q_pip)" if dof == 16 \
        else "every DIP independently actuated"
    return register_hand(
        HandModel(
            name=f"linker{dof}",
            label=f"LinkerHand-class parametric hand: {JOINTS_PER_VARIANT} joints, {dof} actuators",
            build_spec=lambda: build_linker_spec(dof),
            root_body=_name("root"),
            palm_site="palm",
            fingertip_sites=FINGERTIP_SITES,
            mount_quat=MOUNT_QUAT,
            mount_pos=MOUNT_POS,
            cup_pose=_cup_pose(dof),
            notes=(f"Primitive-geometry five-finger hand authored in this project (not the vendor "
                   f"model); {coupled}; palm normal = -y of the palm site frame; total mass "
                   f"{_hand_mass():.3f} kg."),
            licence="MIT (authored in this project; LinkerHand-L20-like kinematics, own dimensions)",
            extra={"joint_count": JOINTS_PER_VARIANT, "actuator_count": dof,
                   "mass_kg": round(_hand_mass(), 3), "palm_normal_site_axis": (0.0, -1.0, 0.0)},
        )
    )


LINKER16 = _register(16)
LINKER20 = _register(20)
