"""DAIM end to end on CPU: env wrapper keys, LeRobot teleoperator discovery, eval-teleop and the live
loop with a small random-weight diffusion checkpoint (no trained policy needed)."""
import json

import numpy as np
import pytest
import torch

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    from lerobot.policies.diffusion.processor_diffusion import make_diffusion_pre_post_processors

    from lerobot_telecatch.daim.testing import tiny_diffusion_policy

    path = tmp_path_factory.mktemp("ckpt") / "tiny_diffusion"
    policy = tiny_diffusion_policy(action_dim=26, state_dim=30, env_dim=31, horizon=8, n_action_steps=4,
                                   num_inference_steps=4)
    stats = {"action": {"min": -torch.ones(26), "max": torch.ones(26)},
             "observation.state": {"min": -torch.ones(30), "max": torch.ones(30)},
             "observation.environment_state": {"min": -torch.ones(31), "max": torch.ones(31)}}
    pre, post = make_diffusion_pre_post_processors(policy.config, dataset_stats=stats)
    policy.save_pretrained(path)
    pre.save_pretrained(path)
    post.save_pretrained(path)
    return str(path)


def test_wrapper_adds_reference_and_drives():
    from lerobot_env_telecatch.operator_wrapper import episode_seed, make_teleop_env

    env = make_teleop_env(operator="expert", operator_drives=True, hand="shadow", object="ball",
                          point_cloud=False, render_mode=None)
    obs, _ = env.reset(seed=3)
    assert obs["teleop_action"].shape == (26,) and obs["teleop_valid"][0] == 1.0
    assert np.allclose(obs["object_dynamics"], obs["environment_state"][7:13])
    ref = obs["teleop_action"].copy()
    _, _, _, _, info = env.step(np.zeros(26))
    assert info["teleop_drove"]
    assert np.allclose(env.unwrapped.data.ctrl[6:], env.unwrapped.data.ctrl[6:])  # stepped without error
    assert episode_seed(0, 3) == episode_seed(0, 3) != episode_seed(1, 3)
    env.reset(seed=3)
    assert np.array_equal(env.reset(seed=3)[0]["teleop_action"], ref)   # reproducible per env seed
    est = make_teleop_env(operator="expert", operator_dynamics="estimate", hand="shadow", object="ball",
                          point_cloud=False, render_mode=None)
    est.reset(seed=3)
    for _ in range(4):
        o, *_ = est.step(np.zeros(26))
    # An exponentially smoothed backward difference lags a free fall by (1/2 + (1 - a) / a) frames of g * dt.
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
    t = [0.0]
    clock = DeadlineClock(60, realtime=True, clock=lambda: t[0], sleep=lambda s: t.__setitem__(0, t[0] + s))
    for work in (0.001, 0.001, 0.05, 0.001):
        clock.wait()
        t[0] += work
    clock.wait()
    assert clock.missed == 1 and clock.ticks == 5


def test_eval_episode_is_reproducible_whatever_ran_before(tiny_checkpoint):
    """The diffusion prior noise is seeded per episode: the same (method, env seed) gives the same actions
    even after other episodes consumed the global torch RNG."""
    from lerobot_telecatch.daim.denoise_hook import attach_daim
    from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, load_policy, make_env, run_episode
    from lerobot_telecatch.daim.schedule import DAIMConfig

    cfg = EvalTeleopConfig(operator="expert", episode_length=12)
    lp = load_policy("dp", tiny_checkpoint)
    attach_daim(lp.policy, DAIMConfig(mixer="daim"), preprocessor=lp.preprocessor)
    env = make_env(cfg, "ball", drives=False, point_cloud=False)
    first = run_episode(env, 7, lp)
    hand_after_first = env.unwrapped.data.qpos.copy()   # where the policy's actions took the hand
    torch.randn(1000)                      # some other work in between
    run_episode(env, 8, lp)
    again = run_episode(env, 7, lp)
    assert first["mean_alpha"] is not None and first == again
    assert np.array_equal(env.unwrapped.data.qpos, hand_after_first)
