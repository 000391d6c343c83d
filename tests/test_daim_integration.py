"""DAIM end to end on CPU: env wrapper keys, LeRobot teleoperator discovery, eval-teleop and the live
loop with a small random-weight diffusion checkpoint (no trained policy needed)."""
import json

import numpy as np
import pytest
import torch
from policy_fixtures import save_checkpoint

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    from tiny_policy import tiny_diffusion_policy

    path = tmp_path_factory.mktemp("ckpt") / "tiny_diffusion"
    policy = tiny_diffusion_policy(action_dim=26, state_dim=30, env_dim=31, horizon=8, n_action_steps=4,
                                   num_inference_steps=4)
    stats = {"action": {"min": -torch.ones(26), "max": torch.ones(26)},
             "observation.state": {"min": -torch.ones(30), "max": torch.ones(30)},
             "observation.environment_state": {"min": -torch.ones(31), "max": torch.ones(31)}}
    return str(save_checkpoint(policy, stats, path))


def test_wrapper_adds_reference_and_drives():
    from lerobot_telecatch.daim.operator_env import episode_seed, make_teleop_env

    env = make_teleop_env(operator="expert", operator_drives=True, hand="shadow", object="ball",
                          point_cloud=False, render_mode=None)
    obs, _ = env.reset(seed=3)
    assert obs["teleop_action"].shape == (26,) and obs["teleop_valid"][0] == 1.0
    assert np.allclose(obs["object_dynamics"], obs["environment_state"][7:13])
    ref = obs["teleop_action"].copy()
    _, _, _, _, info = env.step(np.zeros(26))
    assert info["teleop_drove"]
    # the env executed the reference, not the zero action it was sent: ctrl = low + (ref + 1) / 2 (high - low)
    idx = env.unwrapped.idx
    expected_ctrl = idx.ctrl_low + (ref.astype(np.float64) + 1.0) / 2.0 * (idx.ctrl_high - idx.ctrl_low)
    sent_ctrl = (idx.ctrl_low + idx.ctrl_high) / 2.0
    assert np.allclose(env.unwrapped.data.ctrl, expected_ctrl, atol=1e-6)
    assert not np.allclose(env.unwrapped.data.ctrl[6:], sent_ctrl[6:], atol=1e-3)
    assert episode_seed(0, 3) == episode_seed(0, 3) != episode_seed(1, 3)
    env.reset(seed=3)
    assert np.array_equal(env.reset(seed=3)[0]["teleop_action"], ref)   # reproducible per env seed
    est = make_teleop_env(operator="expert", operator_dynamics="estimate", hand="shadow", object="ball",
                          point_cloud=False, render_mode=None)
    o, _ = est.reset(seed=3)
    assert np.isnan(o["object_dynamics"]).all()   # one pose seen: the velocity is not known yet
    for _ in range(4):
        o, *_ = est.step(np.zeros(26))
    # An exponentially smoothed backward difference lags a free fall by (1/2 + (1 - a) / a) frames of g * dt
    # (less while it starts: the first difference seeds the smoothed value).
    a, dt = 0.5, 1.0 / 60.0
    lag = (0.5 + (1 - a) / a) * 9.81 * dt
    assert np.allclose(o["object_dynamics"][:3], o["environment_state"][7:10], atol=lag + 0.05)


def test_env_config_operator_fields():
    from lerobot_env_telecatch.configuration_telecatch import TelecatchEnvConfig

    plain = TelecatchEnvConfig(point_cloud=False)
    assert "operator" not in plain.gym_kwargs and plain.gym_id.endswith("Catch-v0")
    cfg = TelecatchEnvConfig(point_cloud=False, operator="novice", operator_drives=True)
    assert cfg.gym_id.endswith("CatchTeleop-v0") and cfg.gym_kwargs["operator"] == "novice"
    vec = cfg.create_envs(n_envs=1)["telecatch"][0]
    obs, _ = vec.reset(seed=[0])
    assert {"teleop_action", "teleop_valid", "object_dynamics"} <= set(obs)
    vec.close()


def test_lerobot_teleoperator_discovery():
    from lerobot.teleoperators.config import TeleoperatorConfig
    from lerobot.teleoperators.utils import make_teleoperator_from_config

    import lerobot_telecatch.plugins  # noqa: F401
    from lerobot_env_telecatch.catch_env import TelecatchEnv

    cls = TeleoperatorConfig.get_choice_class("telecatch_synthetic")
    teleop = make_teleoperator_from_config(cls(profile="expert", hand="shadow", seed=0))
    assert type(teleop).__name__ == "SyntheticTeleoperator"
    teleop.connect()
    assert teleop.get_action()["teleop_valid"] == 0.0   # no observation yet
    env = TelecatchEnv(hand="shadow", object="ball", point_cloud=False, render_mode=None)
    obs, _ = env.reset(seed=0)
    teleop.send_feedback({"reset": 0, "observation": obs})
    act = teleop.get_action()
    assert act["teleop_valid"] == 1.0 and len(act) == 27 and set(act) == set(teleop.action_features)
    for name in ("telecatch_glove_udp", "telecatch_glove_replay"):
        assert TeleoperatorConfig.get_choice_class(name) is not None
    udp = make_teleoperator_from_config(TeleoperatorConfig.get_choice_class("telecatch_glove_udp")(port=0))
    udp.connect()
    assert udp.get_action()["teleop_valid"] == 0.0   # silent glove
    udp.disconnect()


def test_eval_teleop_three_modes(tiny_checkpoint, tmp_path):
    from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, run

    out = tmp_path / "eval"
    cfg = EvalTeleopConfig(objects=["ball"], trials=2, operator="expert", policies={"dp": tiny_checkpoint},
                           mixers=["daim", "switch"], episode_length=15, out=str(out), plot=True)
    assert run(cfg) == 0
    res = json.loads((out / "results.json").read_text())
    assert set(res["methods"]) == {"Still hand", "Fixed-time grasp", "Tele-Pure", "policy:dp", "Tele-Catch(dp)",
                                   "switch:dp"}
    assert all(m["mean"]["trials"] == 2 for m in res["methods"].values())
    import mujoco

    assert res["versions"]["mujoco"] == mujoco.__version__   # the physics that made these numbers
    # the baseline rows are the baselines module's policies on the same env seeds
    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_telecatch.baselines import still_cup, success_rate
    from lerobot_telecatch.daim.eval_teleop import episode_seed

    plain = TelecatchEnv(hand="shadow", object="ball", episode_steps=15, point_cloud=False, render_mode=None)
    direct = success_rate(plain, still_cup, [episode_seed(cfg, 0, k) for k in range(2)])
    assert res["methods"]["Still hand"]["mean"]["successes"] == direct.successes
    assert "Tele-Catch(dp)" in (out / "results.md").read_text() and (out / "results.png").is_file()


def test_live_loop_records_shared_autonomy_dataset(tiny_checkpoint, tmp_path):
    from lerobot_telecatch.daim.live import DeadlineClock, TeleopConfig, run

    cfg = TeleopConfig(operator="expert", policy_path=tiny_checkpoint, episodes=1, episode_length=12,
                       realtime=False, record_repo_id="local/test_sa", record_root=str(tmp_path / "ds"),
                       out=str(tmp_path / "live"))
    assert run(cfg) == 0
    frames = [json.loads(x) for x in (tmp_path / "live" / "frames.jsonl").read_text().splitlines()]
    assert len(frames) == 12 and all(0.0 <= f["alpha"] <= 1.0 for f in frames)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/test_sa", root=tmp_path / "ds")
    assert "teleop.action" in ds.features and not any(k.startswith("observation.teleop") for k in ds.features)
    assert len(ds) == 12
    # the project's one schema (what `telecatch collect` writes; the cloud only on request) plus the three
    # shared-autonomy keys
    lerobot_keys = {"timestamp", "frame_index", "episode_index", "index", "task_index"}
    schema = {"observation.state", "observation.environment_state", "action", "next.reward", "next.success",
              "next.done", "episode_split", "teleop.action", "teleop.valid", "daim.alpha"}
    assert set(ds.features) - lerobot_keys == schema
    item = ds[5]
    assert item["episode_split"].item() == 0 and item["observation.state"].shape == (30,)
    np.testing.assert_allclose(item["action"].numpy(), frames[5]["action"], atol=1e-4)   # the executed action
    np.testing.assert_allclose(item["teleop.action"].numpy(), frames[5]["x_ref"], atol=1e-4)
    assert item["daim.alpha"].item() == pytest.approx(frames[5]["alpha"])
    with_cloud = TeleopConfig(operator="expert", episodes=1, episode_length=12, realtime=False,
                              record_repo_id="local/test_sa_cloud", record_root=str(tmp_path / "ds_cloud"),
                              record_point_cloud=True, out=str(tmp_path / "live_cloud"))
    assert run(with_cloud) == 0
    ds = LeRobotDataset("local/test_sa_cloud", root=tmp_path / "ds_cloud")
    assert set(ds.features) - lerobot_keys == schema | {"observation.point_cloud"}
    assert ds[3]["observation.point_cloud"].shape == (1300, 3) and ds[3]["daim.alpha"].item() == 1.0
    t = [0.0]
    clock = DeadlineClock(60, realtime=True, clock=lambda: t[0], sleep=lambda s: t.__setitem__(0, t[0] + s))
    for work in (0.001, 0.001, 0.05, 0.001):
        clock.wait()
        t[0] += work
    clock.wait()
    assert clock.missed == 1 and clock.ticks == 5 and clock.deadlines == 4
    t[0] += 1.0            # an episode reset: not a control tick
    clock.restart()
    clock.wait()
    t[0] += 0.001
    clock.wait()
    assert clock.missed == 1 and clock.deadlines == 5 and clock.missed_fraction == 0.2
    work = clock.work_ms()  # the reset (1 s) is not a tick's work
    assert work["max"] == pytest.approx(50.0) and work["p50"] == pytest.approx(1.0) and len(clock.work_s) == 5


def _recorded_actions(env):
    """Wrap env.step so the executed actions are kept, in the order they reach the simulator (a new
    list each call: an earlier wrapper is removed first)."""
    env.__dict__.pop("step", None)
    actions, step = [], env.step

    def recording_step(action):
        actions.append(np.asarray(action, dtype=np.float64).copy())
        return step(action)

    env.step = recording_step
    return actions


def test_pipelined_live_loop_executes_the_delayed_schedule_of_eval_teleop(tiny_checkpoint, tmp_path):
    """``telecatch teleop`` with the policy in a worker process (async_inference) executes, tick for tick,
    the actions ``eval-teleop --policy_delay_ticks=1`` computes in one process for the same seed."""
    from lerobot_telecatch.core.daim_config import DAIMConfig
    from lerobot_telecatch.daim.denoise_hook import attach_daim
    from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, make_env, run_episode
    from lerobot_telecatch.daim.live import TeleopConfig, run
    from lerobot_telecatch.policies.runtime import load_policy

    cfg = TeleopConfig(operator="expert", policy_path=tiny_checkpoint, episodes=1, episode_length=12, seed=5,
                       realtime=False, async_inference=True, out=str(tmp_path / "live"))
    assert run(cfg) == 0
    summary = json.loads((tmp_path / "live" / "summary.json").read_text())
    assert summary["async_inference"] is True and summary["deadlines"] == 11
    assert summary["late_plan_ticks"] == 0 and summary["plan_waits"] == 0  # not real time: every plan awaited
    live = np.array([json.loads(x)["action"] for x in (tmp_path / "live" / "frames.jsonl").read_text().splitlines()])

    lp = load_policy(tiny_checkpoint, n_action_steps=2, name="dp")
    attach_daim(lp.policy, DAIMConfig(mixer="daim"), preprocessor=lp.preprocessor)
    env = make_env(EvalTeleopConfig(operator="expert", episode_length=12), "ball", drives=False, point_cloud=False)
    delayed = _recorded_actions(env)
    run_episode(env, 5, lp, delay_ticks=1)
    same_tick = _recorded_actions(env)
    run_episode(env, 5, lp, delay_ticks=0)
    assert live.shape == (12, 26)
    np.testing.assert_allclose(live, np.array(delayed), atol=1e-4)  # frames.jsonl rounds to 4 decimals
    assert np.abs(np.array(same_tick[1:]) - np.array(delayed[1:])).max() > 1e-3  # the schedule matters


def test_real_time_loop_runs_late_plans_instead_of_stalling(tiny_checkpoint, tmp_path):
    """At 1 kHz no plan is on time: the loop runs older plans' actions (and waits when none is left)."""
    from lerobot_telecatch.daim.live import TeleopConfig, run

    cfg = TeleopConfig(operator="expert", policy_path=tiny_checkpoint, episodes=1, episode_length=30, seed=5,
                       fps=1000.0, realtime=True, async_inference=True, plan_ahead=3, plan_wait_ms=0.0,
                       out=str(tmp_path / "fast"))
    assert run(cfg) == 0
    summary = json.loads((tmp_path / "fast" / "summary.json").read_text())
    frames = [json.loads(x) for x in (tmp_path / "fast" / "frames.jsonl").read_text().splitlines()]
    assert len(frames) == summary["episodes"][0]["steps"] > 0
    assert summary["late_plan_ticks"] > 0 and summary["episodes"][0]["late_plan_ticks"] == summary["late_plan_ticks"]
    assert 0 < summary["late_plan_fraction"] <= 1 and summary["plan_waits"] >= 0
    assert summary["plan_ms"]["p50"] > 0  # the worker's own time per plan
    assert all(np.isfinite(f["action"]).all() for f in frames)
    indices = [f["plan_index"] for f in frames]
    assert indices[0] == 0 and max(indices) >= 2 and max(indices) < 3  # never past the plan's last action
    assert sum(i >= 2 for i in indices) == summary["late_plan_ticks"]


def test_lookahead_plan_executes_each_plan_one_tick_later():
    from lerobot_telecatch.policies.runtime import LookaheadPlan

    plan = LookaheadPlan()
    # plans made on obs_0, obs_1, obs_2: (action for that tick, action for the tick after)
    executed = [plan.action(np.array([10.0 * t]), np.array([10.0 * t + 1])) for t in range(3)]
    assert [float(a[0]) for a in executed] == [0.0, 1.0, 11.0]
    plan.reset()
    assert float(plan.action(np.array([5.0]), np.array([6.0]))[0]) == 5.0


def test_policy_worker_reports_a_bad_checkpoint(tmp_path):
    from lerobot_telecatch.daim.policy_worker import PolicyWorker, PolicyWorkerError

    with pytest.raises(PolicyWorkerError, match="policy worker failed"):
        PolicyWorker(str(tmp_path / "missing_checkpoint"))


def test_eval_episode_is_reproducible_whatever_ran_before(tiny_checkpoint):
    """The diffusion prior noise is seeded per episode: the same (method, env seed) gives the same actions
    even after other episodes consumed the global torch RNG."""
    from lerobot_telecatch.core.daim_config import DAIMConfig
    from lerobot_telecatch.daim.denoise_hook import attach_daim
    from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, make_env, run_episode
    from lerobot_telecatch.policies.runtime import load_policy

    cfg = EvalTeleopConfig(operator="expert", episode_length=12)
    lp = load_policy(tiny_checkpoint, name="dp")
    attach_daim(lp.policy, DAIMConfig(mixer="daim"), preprocessor=lp.preprocessor)
    env = make_env(cfg, "ball", drives=False, point_cloud=False)
    first = run_episode(env, 7, lp)
    hand_after_first = env.unwrapped.data.qpos.copy()   # where the policy's actions took the hand
    torch.randn(1000)                      # some other work in between
    run_episode(env, 8, lp)
    again = run_episode(env, 7, lp)
    assert first["mean_alpha"] is not None
    np.testing.assert_equal(again, first)  # every outcome and agency metric (NaN where a phase had no step)
    assert np.array_equal(env.unwrapped.data.qpos, hand_after_first)


# (success, dropped, mean alpha, "steps:digest" of tests/trajectory_digest.StepDigest at 4 decimals). First
# recorded from e2bea52 at 6 decimals (issue 12, helper H3: the same on the old and the merged code); on a fresh
# install (2026-12-24: torch 2.11.0, numpy 2.2.6, mujoco 4.1.0, lerobot 0.6.1; some unpinned transitive package
# must differ) the 6-decimal digests moved while outcome and mean alpha did not, and session 11's code (139ffa3)
# gave the same new values as this code: re-recorded at 4 decimals then.
DAIM_EPISODE_SEED_5 = {0: (False, False, 0.000516759, "12:752a7d339f98fd63"),
                       1: (False, False, 0.000516759, "12:d3e9dd223c90cd2f")}
# (ticks, sha256[:16] of the frames.jsonl actions rounded to 4 decimals) of `telecatch teleop`, seed 5
LIVE_ACTIONS_SEED_5 = {"pure": (12, "c42ce2008aa06474"), "sync": (12, "96cff20c891dc784")}


@pytest.mark.parametrize("delay_ticks", [0, 1])
def test_policy_daim_episode_equals_the_recorded_one(tiny_checkpoint, delay_ticks):
    from trajectory_digest import StepDigest

    from lerobot_telecatch.core.daim_config import DAIMConfig
    from lerobot_telecatch.daim.denoise_hook import attach_daim
    from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, make_env, run_episode
    from lerobot_telecatch.policies.runtime import load_policy

    lp = load_policy(tiny_checkpoint, n_action_steps=1 + delay_ticks)
    attach_daim(lp.policy, DAIMConfig(mixer="daim"), preprocessor=lp.preprocessor)
    env = make_env(EvalTeleopConfig(operator="expert", episode_length=12), "ball", drives=False, point_cloud=False)
    steps = StepDigest(env, decimals=4)
    out = run_episode(env, 5, lp, delay_ticks=delay_ticks)
    steps.remove()
    env.close()
    assert (out["success"], out["dropped"], round(out["mean_alpha"], 9), steps.digest()) == \
        DAIM_EPISODE_SEED_5[delay_ticks]


@pytest.mark.parametrize("mode", sorted(LIVE_ACTIONS_SEED_5))
def test_live_loop_actions_equal_the_recorded_ones(tiny_checkpoint, tmp_path, mode):
    import hashlib

    from lerobot_telecatch.daim.live import TeleopConfig, run

    policy = {"sync": dict(policy_path=tiny_checkpoint, async_inference=False, n_action_steps=1)}.get(mode, {})
    cfg = TeleopConfig(operator="expert", episodes=1, episode_length=12, seed=5, realtime=False,
                       out=str(tmp_path / mode), **policy)
    assert run(cfg) == 0
    lines = (tmp_path / mode / "frames.jsonl").read_text().splitlines()
    actions = np.round(np.array([json.loads(x)["action"] for x in lines]), 4) + 0.0
    assert (len(actions), hashlib.sha256(actions.tobytes()).hexdigest()[:16]) == LIVE_ACTIONS_SEED_5[mode]
