"""The env as LeRobot env type ``telecatch``: the config, LeRobot's own ``make_env`` and
``preprocess_observation``, plugin discovery through the installed distribution, and the real
``lerobot-eval`` CLI on a freshly initialised, saved diffusion policy (2 episodes, eval info + video)."""
from __future__ import annotations

import importlib.metadata
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from policy_fixtures import minmax_stats, save_checkpoint

import lerobot_env_telecatch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env, make_env_config
from lerobot.envs.utils import env_to_policy_features, preprocess_observation
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_env_telecatch.configuration_telecatch import OBS_POINT_CLOUD, TelecatchEnvConfig

BIN = Path(sys.executable).parent
N_ACTION, N_STATE, N_ENV = 26, 30, 31  # ShadowHand: 6 base + 20 actuators; 6 base + 24 joints
OBS_KEYS = {OBS_STATE, OBS_ENV_STATE, OBS_POINT_CLOUD}


def test_env_type_is_registered_with_lerobot():
    assert EnvConfig.get_choice_class("telecatch") is TelecatchEnvConfig
    cfg = make_env_config("telecatch", hand="linker16", object="cup")
    assert isinstance(cfg, TelecatchEnvConfig) and cfg.type == "telecatch"
    assert cfg.package_name == "lerobot_env_telecatch" and cfg.gym_id == lerobot_env_telecatch.ENV_ID
    assert cfg.fps == 60 and cfg.episode_length == 50


@pytest.mark.parametrize("hand, n_action, n_state", [("shadow", 26, 30), ("linker16", 22, 26),
                                                     ("linker20", 26, 26)])
def test_config_features_and_their_lerobot_names(hand, n_action, n_state):
    cfg = TelecatchEnvConfig(hand=hand)
    assert cfg.features[ACTION] == PolicyFeature(type=FeatureType.ACTION, shape=(n_action,))
    assert cfg.features["agent_pos"] == PolicyFeature(type=FeatureType.STATE, shape=(n_state,))
    assert cfg.features["environment_state"] == PolicyFeature(type=FeatureType.ENV, shape=(N_ENV,))
    assert cfg.features["point_cloud"].shape == (1300, 3)
    assert set(cfg.features) <= set(cfg.features_map)  # every feature has a LeRobot name
    policy_features = env_to_policy_features(cfg)
    assert set(policy_features) == OBS_KEYS | {ACTION}
    assert policy_features[OBS_STATE].shape == (n_state,) and policy_features[OBS_POINT_CLOUD].shape == (1300, 3)
    no_cloud = TelecatchEnvConfig(hand=hand, point_cloud=False)
    assert "point_cloud" not in no_cloud.features
    assert set(env_to_policy_features(no_cloud)) == {OBS_STATE, OBS_ENV_STATE, ACTION}


def test_config_rejects_an_unknown_hand():
    with pytest.raises(ValueError, match="unknown hand 'allegro'.*linker16.*shadow"):
        TelecatchEnvConfig(hand="allegro")


def test_gym_kwargs_reach_the_env():
    cfg = TelecatchEnvConfig(hand="linker16", object="teapot", launch_mode="drop", episode_length=20,
                             point_cloud=False, randomize=False)
    envs = make_env(cfg, n_envs=1)
    env = envs["telecatch"][0].envs[0].unwrapped
    assert (env.cfg.hand, env.cfg.object, env.cfg.launch.mode) == ("linker16", "teapot", "drop")
    assert env.cfg.episode_steps == 20 and not env.cfg.point_cloud and not env.cfg.randomization.enabled
    assert env._max_episode_steps == 20
    envs["telecatch"][0].close()


def test_make_env_builds_a_vector_env_and_observations_map_to_lerobot_keys():
    envs = make_env(TelecatchEnvConfig(hand="shadow", object="ball"), n_envs=1)
    assert isinstance(envs, dict) and list(envs) == ["telecatch"]
    assert list(envs["telecatch"]) == [0]
    vec = envs["telecatch"][0]
    assert isinstance(vec, gym.vector.VectorEnv) and vec.num_envs == 1
    assert vec.single_action_space.shape == (N_ACTION,)
    obs, info = vec.reset(seed=0)
    assert obs["agent_pos"].shape == (1, N_STATE) and obs["environment_state"].shape == (1, N_ENV)
    assert obs["point_cloud"].shape == (1, 1300, 3) and obs["point_cloud"].dtype == np.float32
    batch = preprocess_observation(obs)
    assert set(batch) == OBS_KEYS
    for key, env_key in [(OBS_STATE, "agent_pos"), (OBS_ENV_STATE, "environment_state"),
                         (OBS_POINT_CLOUD, "point_cloud")]:
        assert isinstance(batch[key], torch.Tensor) and batch[key].dtype == torch.float32
        assert tuple(batch[key].shape) == obs[env_key].shape
        assert np.array_equal(batch[key].numpy(), obs[env_key])
    # what lerobot-eval reads through the vector env
    assert vec.call("_max_episode_steps") == (50,)
    assert isinstance(vec.call("task_description")[0], str) and "ball" in vec.call("task_description")[0]
    assert vec.unwrapped.metadata["render_fps"] == 60
    frame = vec.call("render")[0]
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    obs, reward, terminated, truncated, info = vec.step(np.zeros((1, N_ACTION), dtype=np.float32))
    assert reward.shape == (1,) and terminated.shape == (1,) and "is_success" in info
    vec.close()


def test_make_env_with_two_envs():
    envs = make_env(TelecatchEnvConfig(hand="linker20", object="bottle", point_cloud=False), n_envs=2)
    vec = envs["telecatch"][0]
    obs, _ = vec.reset(seed=[1, 2])
    assert obs["agent_pos"].shape == (2, 26) and not np.array_equal(obs["environment_state"][0],
                                                                     obs["environment_state"][1])
    assert set(preprocess_observation(obs)) == {OBS_STATE, OBS_ENV_STATE}
    vec.close()


def test_operator_env_id_is_registered_by_the_main_package(monkeypatch):
    """``--env.operator=...`` names the gym id that ``lerobot_telecatch.daim.operator_env`` registers; without
    it, one clear error (and an action log without an operator is refused)."""
    from lerobot_env_telecatch.configuration_telecatch import TELEOP_ENV_ID
    from lerobot_telecatch.daim import operator_env

    cfg = TelecatchEnvConfig(point_cloud=False, operator="novice", action_log="steps.jsonl")
    assert cfg.gym_id == TELEOP_ENV_ID == operator_env.TELEOP_ENV_ID
    assert gym.registry[TELEOP_ENV_ID].entry_point == operator_env.TELEOP_ENTRY_POINT
    assert cfg.gym_kwargs["action_log"] == "steps.jsonl" and cfg.gym_kwargs["operator"] == "novice"
    monkeypatch.delitem(gym.registry, TELEOP_ENV_ID)
    with pytest.raises(ModuleNotFoundError, match="needs the lerobot-telecatch package"):
        cfg.create_envs(n_envs=1)
    with pytest.raises(ValueError, match="action_log"):
        TelecatchEnvConfig(point_cloud=False, action_log="steps.jsonl")


def test_plugin_is_discoverable_by_distribution_name():
    """LeRobot imports installed distributions named lerobot_env_* (underscores, equal to the module)."""
    dist = importlib.metadata.distribution("lerobot_env_telecatch")
    assert dist.metadata["Name"] == "lerobot_env_telecatch"
    assert dist.metadata["Name"].startswith("lerobot_env_")


# ---- the real lerobot-eval on a saved, freshly initialised LeRobot diffusion policy

def _save_diffusion_policy(path: Path) -> None:
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    env = gym.make(lerobot_env_telecatch.ENV_ID, hand="shadow", object="ball", point_cloud=False,
                   render_mode=None)
    env.action_space.seed(0)
    states, env_states, actions = [], [], []
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        for _ in range(8):
            action = env.action_space.sample()
            states.append(obs["agent_pos"])
            env_states.append(obs["environment_state"])
            actions.append(action)
            obs, *_ = env.step(action)
    env.close()
    stats = {OBS_STATE: minmax_stats(states), OBS_ENV_STATE: minmax_stats(env_states), ACTION: minmax_stats(actions)}
    cfg = DiffusionConfig(
        input_features={OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(N_STATE,)),
                        OBS_ENV_STATE: PolicyFeature(type=FeatureType.ENV, shape=(N_ENV,))},
        output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(N_ACTION,))},
        pretrained_backbone_weights=None, down_dims=(32, 64), n_obs_steps=2, horizon=8, n_action_steps=4,
        num_inference_steps=2, device="cpu", push_to_hub=False)
    torch.manual_seed(0)
    save_checkpoint(DiffusionPolicy(cfg), stats, path)


def test_lerobot_eval_cli_runs_a_saved_policy_on_telecatch(tmp_path):
    policy_dir, out_dir = tmp_path / "policy", tmp_path / "eval"
    _save_diffusion_policy(policy_dir)
    assert {"config.json", "model.safetensors", "policy_preprocessor.json",
            "policy_postprocessor.json"} <= {p.name for p in policy_dir.iterdir()}
    # the installed distribution, not this checkout's sys.path, must provide the env type
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(HF_HUB_OFFLINE="1", OMP_NUM_THREADS="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    # batch 2: LeRobot's async vector env, whose workers probe the plain env's ``task`` attribute
    cmd = [str(BIN / "lerobot-eval"), f"--policy.path={policy_dir}", "--env.type=telecatch", "--env.hand=shadow",
           "--env.object=teapot", "--env.launch_mode=throw_x", "--env.point_cloud=false", "--eval.n_episodes=2",
           "--eval.batch_size=2", f"--output_dir={out_dir}", "--policy.device=cpu"]
    assert not any("discover_packages_path" in arg for arg in cmd)
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env, cwd=tmp_path)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-4000:]
    assert "Imported third-party plugin: lerobot_env_telecatch" in log
    info = json.loads((out_dir / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2
    task = info["per_task"][0]
    assert task["task_group"] == "telecatch" and len(task["metrics"]["successes"]) == 2
    assert all(np.isfinite(task["metrics"]["sum_rewards"]))
    videos = sorted((out_dir / "videos").rglob("*.mp4"))
    assert videos and all(v.stat().st_size > 1000 for v in videos)
    assert {str(v) for v in videos} >= set(info["overall"]["video_paths"])
