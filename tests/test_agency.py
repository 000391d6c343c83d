"""Agency metrics (how much the robot follows the operator) and the intent benchmark's goal, belief and
error, on hand-computed cases; then the real operator wrapper and eval-teleop on the real env."""
import json
import math

import numpy as np
import pytest

from lerobot_telecatch.daim.agency import episode_agency, masked_mean_distance, phase_masks, summarise
from lerobot_telecatch.daim.intent import INTENTS, IntentFollower, IntentSpec, get_intent, intent_error


def test_phase_masks_split_flight_catch_and_hold():
    contact = [0, 0, 1, 1, 1, 1]   # the step after action t
    holding = [0, 0, 0, 1, 1, 0]
    flight, hold = phase_masks(contact, holding)
    assert flight.tolist() == [True, True, True, False, False, False]   # action 2 was chosen before contact
    assert hold.tolist() == [False, False, False, False, True, True]    # after the first held step (3)


def test_distances_by_hand():
    executed = np.array([[0.0, 0.0], [3.0, 4.0], [1.0, 1.0], [0.0, 2.0]])
    reference = np.zeros((4, 2))
    assert masked_mean_distance(executed, reference, [False, True, True, False]) == pytest.approx((5 + 2 ** 0.5) / 2)
    assert math.isnan(masked_mean_distance(executed, reference, [False] * 4))
    out = episode_agency(executed, reference, valid=[1, 1, 0, 1], in_contact=[0, 1, 1, 1], holding=[0, 0, 1, 1])
    assert out["ref_distance_flight"] == pytest.approx((0 + 5) / 2)    # actions 0, 1
    assert out["ref_distance_hold"] == pytest.approx(2.0)              # action 3 (action 2's reference was stale)


def test_summary_means_over_defined_episodes_and_intent_over_successes():
    eps = [{"success": True, "ref_distance_flight": 1.0, "ref_distance_hold": float("nan"), "intent_error": 0.02},
           {"success": False, "ref_distance_flight": 3.0, "ref_distance_hold": 0.5, "intent_error": 0.5},
           {"success": True, "ref_distance_flight": 2.0, "ref_distance_hold": 1.5, "intent_error": 0.04}]
    s = summarise(eps)
    assert s["ref_distance_flight"] == {"mean": 2.0, "n": 3}
    assert s["ref_distance_hold"] == {"mean": 1.0, "n": 2}
    assert s["intent_error"]["n"] == 2 and s["intent_error"]["mean"] == pytest.approx(0.03)


def test_intent_goal_depends_on_the_env_seed_only():
    spec = INTENTS["lift"]
    goals = [spec.goal(s) for s in range(200)]
    assert goals == [spec.goal(s) for s in range(200)]
    assert spec.goal_low_m <= min(goals) and max(goals) <= spec.goal_high_m and len(set(goals)) == 200
    assert get_intent(None) is None and get_intent("none") is None
    with pytest.raises(ValueError, match="intent='wave'"):
        get_intent("wave")


def test_follower_waits_for_a_secure_object_then_ramps_to_the_goal():
    spec = IntentSpec(secure_distance_m=0.08, secure_speed_mps=0.3, secure_ticks=3, speed_mps=0.6)
    f = IntentFollower(spec, goal_m=0.05, dt=0.1)           # 0.06 m per tick
    palm, still = np.zeros(3), np.zeros(3)
    assert not f.update([0.0, 0.0, 0.05], [0.0, 0.0, -1.0], palm, still)   # falling onto the hand
    assert f.wrist_height(-0.02) == -0.02                                  # not active: the skill's height
    for _ in range(2):
        assert not f.update([0.0, 0.0, 0.04], still, palm, still)
    assert f.update([0.0, 0.0, 0.04], still, palm, still)                 # third secure tick in a row
    assert f.wrist_height(-0.02) == pytest.approx(0.04)                    # -0.02 + 0.06
    assert f.wrist_height(-0.02) == pytest.approx(0.05)                    # reached, stays
    assert f.update([1.0, 0.0, 0.0], [5.0, 0, 0], palm, still)            # latched
    assert intent_error([0.0, 0.01, 0.05, 0.06], 0.05, last_steps=2) == pytest.approx(0.005)
    assert math.isnan(intent_error([], 0.05, 3))


@pytest.fixture(scope="module")
def wrapper():
    from lerobot_telecatch.daim.operator_env import make_teleop_env

    env = make_teleop_env(operator="expert", operator_drives=True, hand="shadow", object="ball", point_cloud=False,
                          intent="lift", episode_steps=75)
    yield env
    env.close()


def test_wrapper_relative_motion_and_intent_info(wrapper):
    """object_relative: the object's distance to the palm and its velocity in the palm's frame, recomputed
    here from the sim's palm axes and the observed positions."""
    base = wrapper.unwrapped

    def local(obs):
        st = obs["environment_state"].astype(np.float64)
        rot = base.data.site_xmat[base.idx.palm_site].reshape(3, 3)
        return rot.T @ (st[0:3] - st[13:16])

    obs, _ = wrapper.reset(seed=4)
    prev = local(obs)
    st = obs["environment_state"].astype(np.float64)
    assert obs["object_relative"][0] == pytest.approx(np.linalg.norm(st[0:3] - st[13:16]), rel=1e-5)
    assert np.isnan(obs["object_relative"][1:]).all()                  # one position seen: unknown
    obs, _, _, _, info = wrapper.step(np.zeros(base.n_actions))
    want = (local(obs) - prev) * base.cfg.control_hz
    assert np.allclose(obs["object_relative"][1:], want, rtol=1e-4, atol=1e-4)
    assert info["intent_goal"] == pytest.approx(INTENTS["lift"].goal(4)) and info["intent_active"] is False


def test_operator_pursues_the_goal_once_secure(wrapper):
    """Tele-Pure with the expert profile on a seed it catches: the operator turns the intent on after the catch
    and ends within a centimetre of its goal height; without the intent it ends elsewhere."""
    from lerobot_telecatch.daim.operator_env import make_teleop_env

    def final_heights(env, seed):
        obs, _ = env.reset(seed=seed)
        zs, active = [], []
        for _ in range(75):
            obs, _, term, trunc, info = env.step(np.zeros(env.unwrapped.n_actions))
            zs.append(obs["agent_pos"][2])
            active.append(info.get("intent_active"))
            if term or trunc:
                break
        return info, np.array(zs), active

    info, zs, active = final_heights(wrapper, 4)
    goal = INTENTS["lift"].goal(4)
    assert info["is_success"] and any(active) and not active[0]
    assert intent_error(zs, goal, 10) < 0.01
    plain = make_teleop_env(operator="expert", operator_drives=True, hand="shadow", object="ball", point_cloud=False,
                            episode_steps=75)
    info2, zs2, _ = final_heights(plain, 4)
    plain.close()
    assert "intent_goal" not in info2 and intent_error(zs2, goal, 10) > 0.02


def test_intent_needs_a_synthetic_operator():
    from lerobot_telecatch.daim.operator_env import make_teleop_env

    with pytest.raises(ValueError, match="intent='lift' needs a synthetic operator"):
        make_teleop_env(operator="udp:0", hand="shadow", object="ball", point_cloud=False, intent="lift")


def test_eval_teleop_writes_agency_and_pareto(tmp_path):
    """Tele-Pure executes the reference (distance 0 in both phases); the still hand does not; the files exist."""
    from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, run

    cfg = EvalTeleopConfig(objects=["ball"], trials=2, seed=4, operator="expert", intent="lift", out=str(tmp_path),
                           progress=False)
    assert run(cfg) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    pure = res["methods"]["Tele-Pure"]["agency"]
    assert pure["ref_distance_flight"] == {"mean": 0.0, "n": 2}
    still = res["methods"]["Still hand"]["agency"]
    assert still["ref_distance_flight"]["mean"] > 0.5
    rows = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert len(rows) == 3 * 2 and {r["method"] for r in rows} == {"Still hand", "Fixed-time grasp", "Tele-Pure"}
    assert all(r["seed"] in (4, 5) for r in rows)
    assert "intent_error" in (tmp_path / "results.md").read_text() and (tmp_path / "pareto.png").stat().st_size > 1000


def test_pareto_colours_follow_the_method_across_panels():
    from lerobot_telecatch.viz.pareto import method_colors

    runs = {"novice": {"methods": {"Tele-Pure": {}, "policy:P": {}, "guarded:P": {}}},
            "expert": {"methods": {"guarded:P": {}, "daim:P:beta_v=1": {}}}}
    colors = method_colors(runs)
    assert colors == {"Tele-Pure": "C0", "policy:P": "C1", "guarded:P": "C2", "daim:P:beta_v=1": "C3"}
