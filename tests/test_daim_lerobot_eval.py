"""The three evaluation modes through the real ``lerobot-eval`` CLI (2 episodes each) on a saved
``dp_u3r`` checkpoint: policy only, Tele-Pure (``--env.operator=novice --env.operator_drives=true``)
and Tele-Catch (``--env.operator=novice --policy.daim.mixer=daim``)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from policy_fixtures import minmax_stats, save_checkpoint

BIN = Path(sys.executable).parent
N_ACTION, N_STATE, N_ENV = 26, 30, 31


def _save_dp_u3r(path: Path) -> None:
    from lerobot.configs import FeatureType, PolicyFeature

    import lerobot_telecatch.plugins  # noqa: F401
    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_telecatch.policies.dp_u3r.configuration_dp_u3r import DPU3RConfig
    from lerobot_telecatch.policies.dp_u3r.modeling_dp_u3r import DPU3RPolicy

    env = TelecatchEnv(hand="shadow", object="ball", point_cloud=True, render_mode=None)
    obs, _ = env.reset(seed=0)
    rows = {"agent_pos": [], "environment_state": [], "point_cloud": []}
    for _ in range(6):
        for key in rows:
            rows[key].append(obs[key])
        obs, *_ = env.step(np.zeros(N_ACTION))
    env.close()
    stats = {"observation.state": minmax_stats(np.stack(rows["agent_pos"])),
             "observation.environment_state": minmax_stats(np.stack(rows["environment_state"])),
             "observation.point_cloud": minmax_stats(np.stack(rows["point_cloud"])),
             "action": {"min": -torch.ones(N_ACTION), "max": torch.ones(N_ACTION)}}
    cfg = DPU3RConfig(
        input_features={"observation.state": PolicyFeature(FeatureType.STATE, (N_STATE,)),
                        "observation.environment_state": PolicyFeature(FeatureType.ENV, (N_ENV,)),
                        "observation.point_cloud": PolicyFeature(FeatureType.STATE, (1300, 3))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (N_ACTION,))},
        down_dims=(16, 32), num_inference_steps=4, device="cpu", push_to_hub=False)
    torch.manual_seed(0)
    save_checkpoint(DPU3RPolicy(cfg), stats, path)


@pytest.fixture(scope="module")
def saved_dp_u3r(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("dp_u3r") / "policy"
    _save_dp_u3r(path)
    return path


MODES = {
    "policy": ["--policy.n_action_steps=1"],
    "tele_pure": ["--env.operator=novice", "--env.operator_drives=true"],
    "tele_catch": ["--env.operator=novice", "--policy.daim.mixer=daim", "--policy.n_action_steps=1"],
}


def _lerobot_eval(policy_dir: Path, out_dir: Path, extra: list[str]) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(HF_HUB_OFFLINE="1", OMP_NUM_THREADS="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    cmd = [str(BIN / "lerobot-eval"), f"--policy.path={policy_dir}", "--env.type=telecatch",
           "--env.hand=shadow", "--env.object=teapot", "--env.launch_mode=throw", "--env.episode_length=40",
           "--eval.n_episodes=2", "--eval.batch_size=1",
           f"--output_dir={out_dir}", "--policy.device=cpu", "--seed=3", *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=out_dir.parent)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    return json.loads((out_dir / "eval_info.json").read_text())


def test_lerobot_eval_three_modes(saved_dp_u3r, tmp_path):
    rewards = {}
    for mode, extra in MODES.items():
        info = _lerobot_eval(saved_dp_u3r, tmp_path / mode, extra)
        metrics = info["per_task"][0]["metrics"]
        assert info["overall"]["n_episodes"] == 2 and len(metrics["successes"]) == 2
        rewards[mode] = metrics["sum_rewards"]
        assert all(np.isfinite(rewards[mode]))
    # the same seeds, three different drivers: the executed actions (so the rewards) differ
    assert rewards["tele_pure"] != rewards["policy"]
    assert rewards["tele_catch"] != rewards["policy"] and rewards["tele_catch"] != rewards["tele_pure"]
    # the same mode twice on the same seeds is reproducible
    again = _lerobot_eval(saved_dp_u3r, tmp_path / "tele_catch_again", MODES["tele_catch"])
    assert again["per_task"][0]["metrics"]["sum_rewards"] == rewards["tele_catch"]
