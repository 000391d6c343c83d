"""Retargeting human glove poses to each robot hand: open hand, fist, pinch; limits; calibration."""
import numpy as np
import pytest

from lerobot_telecatch.core.geometry import quat_to_rpy, rpy_to_quat
from lerobot_telecatch.daim.retarget import (HAND_MAPS, HUMAN_JOINTS, JOINT_INDEX, HumanCalibration, Retargeter,
                                             WristCalibration, WristPose, pose_fist, pose_open, pose_pinch)
from lerobot_telecatch.daim.teleoperators import hand_layout

HANDS = ("shadow", "linker16", "linker20")


def _rt(hand, **kw):
    names, lo, hi, _ = hand_layout(hand)
    return Retargeter(hand, list(names), lo, hi, **kw), list(names)


def _t(rt, names, suffix, targets):
    return targets[[n.rsplit(":", 1)[-1] for n in names].index(suffix)]


@pytest.mark.parametrize("hand", HANDS)
def test_every_actuator_mapped_and_limits_hold(hand):
    rt, names = _rt(hand)
    assert len(HAND_MAPS[hand]) == len(names) - 6
    cal = rt.calibration
    for pose in (pose_open(), pose_fist(), pose_pinch(), 3 * pose_fist(), -2 * pose_fist()):
        t = rt.targets(cal.angles(pose), WristPose(np.array([5.0, -5.0, 0.01]), rpy_to_quat([2.0, 0, 0])))
        assert np.all(t >= rt.low - 1e-12) and np.all(t <= rt.high + 1e-12)
        a = rt.action(cal.angles(pose))
        assert a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)


@pytest.mark.parametrize("hand,flex", [("shadow", ("A_FFJ2", "A_MFJ2", "A_RFJ2", "A_LFJ2", "A_FFJ1")),
                                        ("linker16", ("index_mcp_flex", "middle_pip", "little_mcp_flex")),
                                        ("linker20", ("index_mcp_flex", "ring_dip", "thumb_ip"))])
def test_open_and_fist(hand, flex):
    rt, names = _rt(hand)
    cal = rt.calibration
    t_open, t_fist = rt.targets(cal.angles(pose_open())), rt.targets(cal.angles(pose_fist()))
    for a in flex:
        i = [n.rsplit(":", 1)[-1] for n in names].index(a)
        assert t_open[i] == pytest.approx(max(0.0, rt.low[i]))   # open: flexions at 0 rad
        assert t_fist[i] > t_open[i] + 0.8                       # fist: flexed far
    assert np.allclose(t_open[:6], 0.0)                          # no wrist pose: base at rest


def test_pinch_moves_thumb_and_index_only():
    for hand in HANDS:
        rt, names = _rt(hand)
        cal = rt.calibration
        t_open, t_pinch = rt.targets(cal.angles(pose_open())), rt.targets(cal.angles(pose_pinch()))
        moved = {n.rsplit(":", 1)[-1] for n, a, b in zip(names, t_open, t_pinch) if abs(a - b) > 1e-9}
        assert moved, hand
        for suffix in moved:
            s = suffix.lower()
            assert "th" in s or "ff" in s or "index" in s or "thumb" in s, (hand, suffix)


def test_pinch_brings_fingertips_together_in_sim():
    from lerobot_env_telecatch import sim_state as S
    from lerobot_env_telecatch.catch_env import TelecatchEnv

    for hand in ("shadow", "linker16"):
        env = TelecatchEnv(hand=hand, object="ball", point_cloud=False, randomize=False, render_mode=None)
        env.reset(seed=0)
        env._place_object([1, 1, 2], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])  # out of the way
        rt = Retargeter.for_env(env)
        gaps = {}
        for name, pose in (("open", pose_open()), ("pinch", pose_pinch()), ("fist", pose_fist())):
            a = rt.action(rt.calibration.angles(pose))
            for _ in range(40):
                env.step(a)
            tips, palm = S.fingertip_pos(env.data, env.idx), S.palm_pos(env.data, env.idx)
            gaps[name] = (np.linalg.norm(tips[0] - tips[1]), np.linalg.norm(tips[1:] - palm, axis=1).mean())
        assert gaps["pinch"][0] < 0.6 * gaps["open"][0], (hand, gaps)   # thumb-index gap closes
        assert gaps["fist"][1] < 0.5 * gaps["open"][1], (hand, gaps)    # fingertips curl to the palm


def test_calibration_from_poses_normalises_operator_hand():
    rng = np.random.default_rng(0)
    open_f = rng.uniform(-0.1, 0.1, 20)
    fist_f = open_f + rng.uniform(0.8, 1.5, 20)
    cal = HumanCalibration.from_poses(open_f, fist_f)
    n = cal.normalise(fist_f)
    flex = [i for i, j in enumerate(HUMAN_JOINTS) if not j.endswith("spread")]
    assert np.allclose(n[flex], 1.0) and np.allclose(cal.normalise(open_f), 0.0)
    with pytest.raises(ValueError):
        HumanCalibration(open=np.zeros(20), fist=np.zeros(20))


def test_wrist_pose_to_base_targets():
    wc = WristCalibration(neutral=WristPose(np.array([0.1, 0.2, 0.3]), rpy_to_quat([0, 0, 0.2])), motion_scale=0.5)
    t = wc.base_targets(WristPose(np.array([0.2, 0.2, 0.3]), rpy_to_quat([0.0, 0.1, 0.2])))
    assert np.allclose(t[:3], [0.05, 0.0, 0.0])
    assert np.allclose(quat_to_rpy(rpy_to_quat([0.3, -0.2, 0.1])), [0.3, -0.2, 0.1])
    assert abs(t[4] - 0.1) < 0.02


# ---- the inverse mapping (robot targets -> the human pose that commands them) -------------------------

def _flex_pairs(hand):
    """Human joints the hand's map only sees as a weighted sum (the DIP folded into the PIP servo)."""
    return {"shadow": [(f, 0.6, 0.4) for f in ("index", "middle", "ring", "little")],
            "linker16": [(f, 0.8, 0.2) for f in ("index", "middle", "ring", "little")],
            "linker20": []}[hand]


@pytest.mark.parametrize("hand", HANDS)
def test_inverse_round_trip_open_fist_pinch(hand):
    rt, names = _rt(hand)
    cal = rt.calibration
    wrist = WristPose(np.array([0.03, -0.02, 0.01]), rpy_to_quat([0.1, -0.2, 0.3]))
    for name, pose in (("open", pose_open()), ("fist", pose_fist()), ("pinch", pose_pinch())):
        t = rt.targets(cal.angles(pose), wrist)
        angles, w = rt.inverse(t)
        assert np.allclose(rt.targets(angles, w), t, atol=1e-6), (hand, name)      # robot side: exact
        assert np.allclose(w.pos, wrist.pos) and abs(abs(np.dot(w.quat, wrist.quat)) - 1) < 1e-9
        n = cal.normalise(angles)
        folded = {JOINT_INDEX[f"{f}_{j}"] for f, *_ in _flex_pairs(hand) for j in ("pip_flex", "dip_flex")}
        free = [i for i in range(20) if i not in folded]
        assert np.allclose(n[free], pose[free], atol=1e-4), (hand, name)          # human side: exact ...
        for f, wp, wd in _flex_pairs(hand):                                          # ... up to the DIP split
            p, d = JOINT_INDEX[f"{f}_pip_flex"], JOINT_INDEX[f"{f}_dip_flex"]
            assert wp * n[p] + wd * n[d] == pytest.approx(wp * pose[p] + wd * pose[d], abs=1e-6)
            assert n[p] == pytest.approx(n[d], abs=1e-6)                             # the DIP follows the PIP
    if hand == "linker20":                                                           # a 1:1 map: all exact
        assert np.allclose(cal.normalise(rt.robot_to_human(rt.hand_targets(cal.angles(pose_pinch())))),
                           pose_pinch(), atol=1e-4)


@pytest.mark.parametrize("hand", HANDS)
def test_inverse_is_exact_on_the_maps_image(hand):
    """Any robot pose a glove can command comes back exactly (forward o inverse = identity there),
    with any operator calibration; the action-level helper agrees."""
    rt, names = _rt(hand)
    rng = np.random.default_rng(1)
    other = HumanCalibration.from_poses(rng.uniform(-0.1, 0.1, 20), rng.uniform(0.9, 1.6, 20))
    for _ in range(20):
        n = rng.uniform(0.0, 1.0, 20)
        t = rt.hand_targets(rt.calibration.angles(n))
        assert np.allclose(rt.hand_targets(rt.robot_to_human(t)), t, atol=1e-6)
        back = Retargeter(hand, names, rt.low, rt.high, other)
        assert np.allclose(back.hand_targets(rt.robot_to_human(t, other)), t, atol=1e-6)
        a = rt.action(rt.calibration.angles(n), WristPose(np.array([0.05, 0.0, -0.03]), rpy_to_quat([0, 0.2, 0])))
        ang, w = rt.action_to_human(a)
        assert np.allclose(rt.action(ang, w), a, atol=1e-5)


def test_inverse_of_what_a_glove_cannot_command():
    """ShadowHand's wrist joints (A_WRJ1, A_WRJ0) and middle-finger spread are not driven by the glove:
    the inverse reproduces every other actuator and leaves those at their constant value."""
    rt, names = _rt("shadow")
    t = rt.hand_targets(rt.calibration.angles(pose_pinch()))
    wish = t.copy()
    sfx = [n.rsplit(":", 1)[-1] for n in names[6:]]
    for a, v in (("A_WRJ0", -0.5), ("A_WRJ1", 0.1), ("A_MFJ3", 0.2)):
        wish[sfx.index(a)] = v
    got = rt.hand_targets(rt.robot_to_human(wish))
    fixed = [sfx.index(a) for a in ("A_WRJ0", "A_WRJ1", "A_MFJ3")]
    assert np.allclose(got[fixed], 0.0)
    rest = [i for i in range(len(sfx)) if i not in fixed]
    assert np.allclose(got[rest], t[rest], atol=1e-6)
