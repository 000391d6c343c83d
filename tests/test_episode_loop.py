"""The one episode loop (``lerobot_telecatch.core.episode``): its hooks, and the trajectories of the loops it
replaced, pinned to digests recorded from the code before the merge.

The expected digests below were computed by /tmp/h3_ref/digests.py (issue 12, helper H3) on ``git archive``
of commit e2bea52, where ``baselines.run_episode``, ``expert/evaluate.run_expert_episode`` and
``eval_teleop.run_episode`` each had a loop of their own; the same script on the merged code gives the same
digests. A digest changes when the env's physics, the observation or a loop's order of calls changes: if an
intended change of the env moves them, re-record them (``StepDigest`` in tests/trajectory_digest.py).
"""
from __future__ import annotations

import numpy as np
import pytest
from trajectory_digest import StepDigest

# (success, dropped, "steps:digest") per episode, recorded from e2bea52 (see the module doc)
BASELINE_EPISODES = {("still_cup", 0): (False, True, "18:8f97a3a009756c55"),
                     ("still_cup", 1): (True, False, "50:4960c07bb798845c"),
                     ("fixed_time_grasp_14", 0): (False, True, "18:dc79fadfd2e2541c")}
EXPERT_EPISODE_SEED_3 = (True, False, "50:e4e678721f319193")
TELE_PURE_NOVICE_SEED_0 = (False, False, "20:cf092ede87e40a11")


@pytest.fixture(scope="module")
def headless_ball():
    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_env_telecatch.config import headless_config

    env = TelecatchEnv(hand="shadow", object="ball", config=headless_config(), point_cloud=False, render_mode=None)
    yield env
    env.close()


@pytest.fixture(scope="module")
def shipped_expert():
    """The Gaussian ``expert_shadow`` the digests were recorded with (no longer the hand's default)."""
    from lerobot_telecatch.core.resources import package_file
    from lerobot_telecatch.expert.checkpoint import ExpertPolicy

    return ExpertPolicy.load(package_file("checkpoints/expert_shadow"))


def test_hooks_see_the_reset_and_each_step_in_order(headless_ball):
    from lerobot_telecatch.core.episode import run_episode

    calls, taken_in = [], []

    def act(obs, step):
        calls.append(("act", step))
        taken_in.append(obs["environment_state"].copy())
        return np.zeros(headless_ball.n_actions)

    def on_step(obs, action, reward, terminated, truncated, info):
        calls.append(("step", len(calls)))
        assert np.array_equal(obs["environment_state"], taken_in[-1])  # the observation the action saw
        assert action.shape == (headless_ball.n_actions,) and isinstance(info, dict)

    ep = run_episode(headless_ball, 1, act, on_reset=lambda obs: calls.append(("reset", 0)), on_step=on_step)
    assert calls[0] == ("reset", 0) and [c[0] for c in calls[1:3]] == ["act", "step"]
    assert [c for c in calls if c[0] == "act"] == [("act", k) for k in range(ep.steps)]
    assert ep.steps == 50 and ep.success is True and ep.dropped is False  # still_cup seed 1 catches (below)
    assert np.array_equal(ep.first_obs["environment_state"], taken_in[0]) and ep.frames == []


@pytest.mark.parametrize("name, seed", sorted(BASELINE_EPISODES))
def test_baseline_episodes_equal_the_recorded_ones(headless_ball, name, seed):
    from lerobot_telecatch import baselines

    policy = baselines.still_cup if name == "still_cup" else baselines.fixed_time_grasp(14)
    steps = StepDigest(headless_ball)
    info = baselines.run_episode(headless_ball, policy, seed)
    steps.remove()
    assert (bool(info["is_success"]), bool(info["dropped"]), steps.digest()) == BASELINE_EPISODES[(name, seed)]


def test_expert_episode_equals_the_recorded_one_by_both_routes(headless_ball, shipped_expert):
    """``run_expert_episode`` (the evaluator's and the collector's) and ``expert_as_policy`` (the demo's)
    run the same episode; both equal the recorded one."""
    from lerobot_telecatch import baselines
    from lerobot_telecatch.expert.evaluate import expert_as_policy, expert_slot, run_expert_episode

    steps = StepDigest(headless_ball)
    seen = []
    info = run_expert_episode(headless_ball, shipped_expert, expert_slot(shipped_expert, "ball"),
                              len(shipped_expert.meta.objects), 3, lambda obs, *rest: seen.append(obs))
    assert (bool(info["is_success"]), bool(info["dropped"]), steps.digest()) == EXPERT_EPISODE_SEED_3
    assert len(seen) == 50
    steps.reset()
    info = baselines.run_episode(headless_ball, expert_as_policy(shipped_expert), 3)
    steps.remove()
    assert (bool(info["is_success"]), bool(info["dropped"]), steps.digest()) == EXPERT_EPISODE_SEED_3


def test_tele_pure_episode_equals_the_recorded_one():
    from lerobot_telecatch.daim import eval_teleop as et

    env = et.make_env(et.EvalTeleopConfig(operator="novice", episode_length=20), "ball", drives=True,
                      point_cloud=False)
    steps = StepDigest(env)
    out = et.run_episode(env, 0, None)
    steps.remove()
    env.close()
    assert (out["success"], out["dropped"], steps.digest()) == TELE_PURE_NOVICE_SEED_0
    assert out["mean_alpha"] is None


def test_recorded_frames_are_one_more_than_the_steps():
    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_telecatch.core.episode import run_episode

    env = TelecatchEnv(hand="shadow", object="ball", episode_steps=11, point_cloud=False, render_mode="rgb_array")
    ep = run_episode(env, 0, lambda obs, step: np.zeros(env.n_actions), record=True)
    env.close()
    assert len(ep.frames) == ep.steps + 1 and ep.steps >= 1 and ep.frames[0].ndim == 3
