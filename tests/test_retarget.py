"""Retargeting human glove poses to each robot hand: open hand, fist, pinch; limits; calibration."""
import numpy as np
import pytest

from lerobot_telecatch.daim.retarget import (HAND_MAPS, HUMAN_JOINTS, JOINT_INDEX, HumanCalibration, Retargeter,
                                             WristCalibration, WristPose, pose_fist, pose_open, pose_pinch,
                                             quat_to_rpy, rpy_to_quat)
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
