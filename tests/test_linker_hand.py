"""The parametric LinkerHand-class hands (`linker16`, `linker20`): structure, mounting and dynamics."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lerobot_env_telecatch.hands import FINGER_NAMES, get_hand
from lerobot_env_telecatch.hands.linker import actuated_joints, build_linker_spec

TIMESTEP = 1.0 / 300.0      # s, the env's physics step
BASE_HEIGHT = 0.5           # m, base origin above the floor
PREFIX = "hand/"
VARIANTS = {"linker16": 16, "linker20": 20}
JOINT_COUNT = 20            # hinge joints in both variants


def _scene(hand_name: str, extra=None) -> mujoco.MjModel:
    """World with a floor and a joint-less base at BASE_HEIGHT carrying the hand (env attach pattern).

    `extra(spec)` may add bodies to the world before compiling.
    """
    hand = get_hand(hand_name)
    spec = mujoco.MjSpec()
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    base = spec.worldbody.add_body(name="base", pos=[0.0, 0.0, BASE_HEIGHT])
    frame = base.add_frame(pos=list(hand.mount_pos), quat=list(hand.mount_quat))
    hand_spec = hand.build_spec()
    frame.attach_body(hand_spec.body(hand.root_body), PREFIX, "")
    if extra is not None:
        extra(spec)
    return spec.compile()


def _actuator_joint_qpos_adr(model: mujoco.MjModel) -> np.ndarray:
    return model.jnt_qposadr[model.actuator_trnid[:, 0]]


def _cup_targets(model: mujoco.MjModel, hand_name: str) -> np.ndarray:
    """The hand's cup pose as actuator targets, rad."""
    low, high = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    normalised = np.asarray(get_hand(hand_name).cup_pose)
    return low + 0.5 * (normalised + 1.0) * (high - low)


def _set_pose(model: mujoco.MjModel, data: mujoco.MjData, targets: np.ndarray) -> None:
    """Put actuated joints at `targets` (rad), coupled joints where their equality wants them."""
    data.qpos[_actuator_joint_qpos_adr(model)] = targets
    for eq in range(model.neq):
        follower, leader = model.jnt_qposadr[model.eq_obj1id[eq]], model.jnt_qposadr[model.eq_obj2id[eq]]
        data.qpos[follower] = np.polyval(model.eq_data[eq, 4::-1], data.qpos[leader])
    data.ctrl[:] = targets
    mujoco.mj_forward(model, data)


def _tip_to_palm_distances(data: mujoco.MjData, hand_name: str) -> np.ndarray:
    hand = get_hand(hand_name)
    palm = data.site(PREFIX + hand.palm_site).xpos
    return np.array([np.linalg.norm(data.site(PREFIX + tip).xpos - palm) for tip in hand.fingertip_sites])


@pytest.mark.parametrize("hand_name", VARIANTS)
def test_standalone_spec_has_one_root_and_exact_counts(hand_name):
    dof = VARIANTS[hand_name]
    spec = build_linker_spec(dof)
    top_level = [body.name for body in spec.worldbody.bodies]
    assert top_level == [get_hand(hand_name).root_body]
    model = spec.compile()
    assert model.nu == dof
    assert model.njnt == JOINT_COUNT
    assert model.neq == (4 if dof == 16 else 0)
    assert model.npair >= 2
    assert 0.8 <= model.body_subtreemass[0] <= 1.2  # kg
    # cup_pose is computed from actuated_joints(): it must list the actuators in model order
    assert [model.actuator(a).name for a in range(model.nu)] == [name for name, _ in actuated_joints(dof)]


def test_unsupported_dof_is_rejected():
    with pytest.raises(ValueError):
        build_linker_spec(18)


@pytest.mark.parametrize("hand_name", VARIANTS)
def test_attached_actuators_are_bounded_position_servos(hand_name):
    model = _scene(hand_name)
    assert model.nu == VARIANTS[hand_name]
    assert model.njnt == JOINT_COUNT  # the base has no joint
    assert math.isclose(model.opt.timestep, TIMESTEP)
    for act in range(model.nu):
        assert model.actuator_trntype[act] == mujoco.mjtTrn.mjTRN_JOINT
        assert model.actuator_ctrllimited[act] and model.actuator_forcelimited[act]
        low, high = model.actuator_ctrlrange[act]
        joint_low, joint_high = model.jnt_range[model.actuator_trnid[act, 0]]
        assert np.isfinite([low, high]).all() and low < high
        assert joint_low - 1e-9 <= low and high <= joint_high + 1e-9
        assert high <= 1.7  # radians survived the attach into a degree-default parent spec
        kp = model.actuator_gainprm[act, 0]
        assert kp > 0 and model.actuator_biasprm[act, 1] == pytest.approx(-kp)
        assert 0 < model.actuator_forcerange[act, 1] <= 5.0  # N*m
    hand = get_hand(hand_name)
    assert len(hand.cup_pose) == model.nu and np.all(np.abs(hand.cup_pose) <= 1.0)
    assert hand.fingertip_sites == tuple(f"{finger}_tip" for finger in FINGER_NAMES)


@pytest.mark.parametrize("hand_name", VARIANTS)
def test_mount_puts_palm_up_at_base_origin(hand_name):
    hand = get_hand(hand_name)
    model = _scene(hand_name)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    palm = data.site(PREFIX + hand.palm_site)
    palm_normal = -palm.xmat.reshape(3, 3)[:, 1]  # the palm faces -y of its site frame
    assert math.degrees(math.acos(np.clip(palm_normal[2], -1, 1))) < 5.0
    assert np.linalg.norm(palm.xpos - [0.0, 0.0, BASE_HEIGHT]) < 0.02
    tips = {finger: data.site(PREFIX + site).xpos for finger, site in zip(FINGER_NAMES, hand.fingertip_sites)}
    for finger in FINGER_NAMES[1:]:
        assert tips[finger][0] > palm.xpos[0] + 0.05
    assert tips["thumb"][0] > palm.xpos[0]
    assert tips["thumb"][1] < -0.03
    assert tips["index"][1] < tips["middle"][1] < tips["ring"][1] < tips["little"][1]


@pytest.mark.parametrize("hand_name", VARIANTS)
def test_full_command_closes_fingers_stably(hand_name):
    model = _scene(hand_name)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    open_distances = _tip_to_palm_distances(data, hand_name)
    data.ctrl[:] = model.actuator_ctrlrange[:, 1]
    worst_overshoot = 0.0
    for _ in range(int(round(1.0 / TIMESTEP))):
        mujoco.mj_step(model, data)
        beyond_low = model.jnt_range[:, 0] - data.qpos
        beyond_high = data.qpos - model.jnt_range[:, 1]
        worst_overshoot = max(worst_overshoot, beyond_low.max(), beyond_high.max())
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert worst_overshoot < 0.05  # rad
    closed_distances = _tip_to_palm_distances(data, hand_name)
    assert np.all(closed_distances < open_distances - 0.02), (open_distances, closed_distances)
    # and the servos got there (within 0.1 rad of the command)
    reached = data.qpos[_actuator_joint_qpos_adr(model)]
    assert np.all(np.abs(reached - data.ctrl) < 0.1)


def test_linker16_dip_follows_pip():
    model = _scene("linker16")
    data = mujoco.MjData(model)
    for finger, pip_target in zip(("index", "middle", "ring", "little"), (0.4, 0.8, 1.2, 1.6)):
        data.actuator(f"{PREFIX}linker:{finger}_pip").ctrl = pip_target
    for _ in range(300):
        mujoco.mj_step(model, data)
    for finger, pip_target in zip(("index", "middle", "ring", "little"), (0.4, 0.8, 1.2, 1.6)):
        pip = data.joint(f"{PREFIX}linker:{finger}_pip").qpos[0]
        dip = data.joint(f"{PREFIX}linker:{finger}_dip").qpos[0]
        assert pip == pytest.approx(pip_target, abs=0.05)
        assert dip == pytest.approx(0.75 * pip, abs=0.05)
    assert not any(model.actuator(a).name.endswith("_dip") for a in range(model.nu))


def test_linker20_dip_is_independent():
    model = _scene("linker20")
    data = mujoco.MjData(model)
    data.actuator(f"{PREFIX}linker:index_pip").ctrl = 1.2
    data.actuator(f"{PREFIX}linker:index_dip").ctrl = 0.0
    for _ in range(300):
        mujoco.mj_step(model, data)
    assert data.joint(f"{PREFIX}linker:index_pip").qpos[0] == pytest.approx(1.2, abs=0.05)
    assert abs(data.joint(f"{PREFIX}linker:index_dip").qpos[0]) < 0.05


SPHERE_RADIUS = 0.05   # m
SPHERE_MASS = 0.10     # kg
DROP_HEIGHT = 0.20     # m, sphere bottom above the palm site at release


def _add_sphere(spec: mujoco.MjSpec, offset_xy=(0.0, 0.0)) -> None:
    """A free 100 g ball, `offset_xy` (m) off the palm site, its bottom DROP_HEIGHT above the palm."""
    start_z = BASE_HEIGHT + DROP_HEIGHT + SPHERE_RADIUS
    ball = spec.worldbody.add_body(name="ball", pos=[offset_xy[0], offset_xy[1], start_z])
    ball.add_freejoint(name="ball")
    ball.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[SPHERE_RADIUS, 0, 0],
                  mass=SPHERE_MASS, contype=1, conaffinity=1, friction=[1.0, 0.005, 0.0001])


@pytest.mark.parametrize("offset_xy", [(0.0, 0.0), (0.015, 0.0), (-0.015, 0.0), (0.0, 0.015), (0.0, -0.015)])
@pytest.mark.parametrize("hand_name", VARIANTS)
def test_sphere_dropped_on_cupped_hand_does_not_tunnel(hand_name, offset_xy):
    model = _scene(hand_name, extra=lambda spec: _add_sphere(spec, offset_xy))
    data = mujoco.MjData(model)
    _set_pose(model, data, _cup_targets(model, hand_name))
    palm_z = data.site(PREFIX + get_hand(hand_name).palm_site).xpos[2]
    ball = model.body("ball").id
    lowest = np.inf
    for _ in range(int(round(1.5 / TIMESTEP))):
        mujoco.mj_step(model, data)
        lowest = min(lowest, data.xpos[ball, 2])
    assert np.isfinite(data.qpos).all()
    assert lowest > palm_z - 0.02
    assert data.xpos[ball, 2] > palm_z - 0.02
    assert np.linalg.norm(data.xpos[ball, :2]) < 0.1  # still in the hand, not rolled off


# Servo targets (rad) that press the thumb pad onto the index pad (found by a kinematic search).
PINCH_TARGETS = {"thumb_cmc_rot": 1.04, "thumb_cmc_abd": 0.10, "thumb_mcp": 0.36, "thumb_ip": 0.50,
                 "index_mcp_abd": -0.12, "index_mcp_flex": 0.87, "index_pip": 0.98, "index_dip": 0.88}


@pytest.mark.parametrize("hand_name", VARIANTS)
def test_thumb_index_pinch_makes_contact(hand_name):
    model = _scene(hand_name)
    data = mujoco.MjData(model)
    actuator_names = {model.actuator(a).name for a in range(model.nu)}
    for joint, target in PINCH_TARGETS.items():
        if f"{PREFIX}linker:{joint}" in actuator_names:  # linker16 has no DIP servo
            data.actuator(f"{PREFIX}linker:{joint}").ctrl = target
    for _ in range(300):
        mujoco.mj_step(model, data)
    pinch = {f"{PREFIX}linker:thumb_distal", f"{PREFIX}linker:index_distal"}
    touching = [c for c in data.contact[:data.ncon]
                if {model.geom(c.geom1).name, model.geom(c.geom2).name} == pinch]
    assert touching and min(c.dist for c in touching) > -0.003  # in contact, not interpenetrating
