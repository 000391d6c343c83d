"""The shared-autonomy modes through the real ``lerobot-eval`` CLI (2 episodes each) on a saved ``dp_u3r``
checkpoint, checked on what the env executed (``--env.action_log``, ``lerobot_telecatch/daim/action_log.py``):

- ``--policy.daim.mixer=teleop``: the executed action is the operator's reference (the hook's alpha = 1),
  with two envs (``AsyncVectorEnv``: the operator env's gym id must resolve in LeRobot's worker processes);
- ``--policy.daim.mixer=none``: the executed action is the policy's own, recomputed by replaying the logged
  actions in a fresh process that builds the env and the policy as ``lerobot-eval`` does (same seed);
- ``--env.operator_drives=true`` (Tele-Pure): the reference is executed, whatever the policy sent;
- ``--policy.daim.mixer=daim`` (Tele-Catch): runs, and reruns identically on the same seeds."""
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

from lerobot_telecatch.daim.action_log import read_action_log

BIN = Path(sys.executable).parent
TESTS = Path(__file__).resolve().parent
SEED, EPISODE_LENGTH = 3, 40
ENV_ARGS = {"hand": "shadow", "object": "teapot", "launch_mode": "throw", "episode_length": EPISODE_LENGTH,
            "operator": "novice"}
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


def _clean_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(HF_HUB_OFFLINE="1", OMP_NUM_THREADS="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    return env


def _lerobot_eval(policy_dir: Path, out_dir: Path, extra: list[str], batch_size: int = 1) -> tuple[dict, list[dict]]:
    """Run the real CLI; returns eval_info.json and the env's action log."""
    log = out_dir.parent / f"{out_dir.name}_actions.jsonl"
    cmd = [str(BIN / "lerobot-eval"), f"--policy.path={policy_dir}", "--env.type=telecatch",
           *[f"--env.{k}={v}" for k, v in ENV_ARGS.items()], f"--env.action_log={log}",
           "--eval.n_episodes=2", f"--eval.batch_size={batch_size}",
           f"--output_dir={out_dir}", "--policy.device=cpu", f"--seed={SEED}", *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=_clean_env(), cwd=out_dir.parent)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    info = json.loads((out_dir / "eval_info.json").read_text())
    metrics = info["per_task"][0]["metrics"]
    assert info["overall"]["n_episodes"] == 2 and len(metrics["successes"]) == 2
    assert all(np.isfinite(metrics["sum_rewards"]))
    return info, read_action_log(log)


def replay_policy_actions(policy_dir: str, log_path: str, out_path: str) -> None:
    """In a fresh process: build the env and the policy in lerobot-eval's order after ``set_seed`` (so the
    sampling noise is the same), replay each logged episode's executed actions and write the policy's own
    action (no DAIM) at every logged step. Mirrors ``lerobot_eval.eval_main`` / ``rollout`` (LeRobot 0.6.1)."""
    import torch
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.factory import make_env, make_env_pre_post_processors
    from lerobot.envs.utils import preprocess_observation
    from lerobot.policies import make_policy, make_pre_post_processors
    from lerobot.utils.random_utils import set_seed

    from lerobot_env_telecatch.configuration_telecatch import TelecatchEnvConfig

    rows = read_action_log(log_path)
    env_cfg = TelecatchEnvConfig(**ENV_ARGS)
    policy_cfg = PreTrainedConfig.from_pretrained(policy_dir)
    policy_cfg.pretrained_path, policy_cfg.device, policy_cfg.n_action_steps = policy_dir, "cpu", 1
    policy_cfg.daim.mixer = "none"
    set_seed(SEED)
    env = make_env(env_cfg, n_envs=1)["telecatch"][0]
    policy = make_policy(cfg=policy_cfg, env_cfg=env_cfg, rename_map={})
    policy.eval()
    pre, post = make_pre_post_processors(policy_cfg=policy_cfg, pretrained_path=policy_dir, preprocessor_overrides={
        "device_processor": {"device": "cpu"}, "rename_observations_processor": {"rename_map": {}}})
    env_pre, _ = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy_cfg)
    own = []
    with torch.no_grad():
        for episode in sorted({r["episode"] for r in rows}):
            steps = [r for r in rows if r["episode"] == episode]
            policy.reset()
            obs, _ = env.reset(seed=[steps[0]["seed"]])
            for row in steps:
                batch = preprocess_observation(obs)
                batch["task"] = list(env.call("task_description"))
                with torch.inference_mode():
                    action = post(policy.select_action(pre(env_pre(batch))))
                own.append(action[0].numpy().astype(float).tolist())
                obs, *_ = env.step(row["executed"][None])
    env.close()
    Path(out_path).write_text(json.dumps(own))


def _policy_own_actions(policy_dir: Path, log_path: Path, tmp_path: Path) -> np.ndarray:
    out = tmp_path / "own_actions.json"
    code = (f"import sys; sys.path.insert(0, {str(TESTS)!r}); import test_daim_lerobot_eval as t; "
            f"t.replay_policy_actions({str(policy_dir)!r}, {str(log_path)!r}, {str(out)!r})")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env=_clean_env(), cwd=tmp_path)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    return np.array(json.loads(out.read_text()))


def _stack(rows: list[dict], key: str) -> np.ndarray:
    return np.stack([r[key] for r in rows])


def test_teleop_mixer_executes_the_reference_through_lerobot_eval(saved_dp_u3r, tmp_path):
    _, rows = _lerobot_eval(saved_dp_u3r, tmp_path / "teleop", ["--policy.daim.mixer=teleop",
                                                                "--policy.n_action_steps=1"], batch_size=2)
    assert len({r["pid"] for r in rows}) == 2           # two worker processes (AsyncVectorEnv)
    # (an env whose episode ended is auto-reset, unseeded, and stepped until the other one ends)
    assert {r["seed"] for r in rows} - {None} == {SEED, SEED + 1}
    valid = [r for r in rows if r["reference_valid"]]
    assert len(valid) == len(rows)                      # the synthetic operator always has a reference
    # the policy itself sent the reference (alpha = 1 at every denoising step), and the env executed it
    np.testing.assert_allclose(_stack(valid, "sent"), _stack(valid, "reference"), rtol=0, atol=1e-5)
    np.testing.assert_array_equal(_stack(rows, "executed"), _stack(rows, "sent"))


def test_no_mixer_executes_the_policys_own_action_through_lerobot_eval(saved_dp_u3r, tmp_path):
    _, rows = _lerobot_eval(saved_dp_u3r, tmp_path / "none", ["--policy.daim.mixer=none",
                                                              "--policy.n_action_steps=1"])
    # an episode ends early when the object drops; lerobot-eval's autoreset then starts an unlogged one
    assert [r["seed"] for r in rows if r["step"] == 0] == [SEED, SEED + 1]
    sent, executed, reference = (_stack(rows, k) for k in ("sent", "executed", "reference"))
    np.testing.assert_array_equal(executed, sent)
    assert np.abs(sent - reference).max() > 0.1         # the reference was there, and was not executed
    own = _policy_own_actions(saved_dp_u3r, tmp_path / "none_actions.jsonl", tmp_path)
    np.testing.assert_allclose(executed, own, rtol=0, atol=1e-5)


def test_tele_pure_and_tele_catch_through_lerobot_eval(saved_dp_u3r, tmp_path):
    _, pure = _lerobot_eval(saved_dp_u3r, tmp_path / "tele_pure", ["--env.operator_drives=true"])
    valid = [r for r in pure if r["reference_valid"]]
    assert valid and len(valid) == len(pure)
    np.testing.assert_array_equal(_stack(valid, "executed"), _stack(valid, "reference"))
    assert np.abs(_stack(valid, "sent") - _stack(valid, "reference")).max() > 0.1  # the policy's action: ignored
    catch_args = ["--policy.daim.mixer=daim", "--policy.n_action_steps=1"]
    info, catch = _lerobot_eval(saved_dp_u3r, tmp_path / "tele_catch", catch_args)
    again, catch_again = _lerobot_eval(saved_dp_u3r, tmp_path / "tele_catch_again", catch_args)
    np.testing.assert_array_equal(_stack(catch, "executed"), _stack(catch_again, "executed"))
    assert again["per_task"][0]["metrics"]["sum_rewards"] == info["per_task"][0]["metrics"]["sum_rewards"]


def test_hold_mixers_and_intent_through_lerobot_eval(saved_dp_u3r, tmp_path):
    """``--policy.daim.mixer=handover`` / ``guarded`` / ``anchored`` need ``observation.object_relative`` in the batch (the
    hook raises without it) and ``--env.intent=lift`` reaches the operator: the runs complete, and in flight
    (a random policy never holds the object) the executed actions are DAIM's."""
    args = ["--policy.n_action_steps=1", "--env.intent=lift"]
    _, daim = _lerobot_eval(saved_dp_u3r, tmp_path / "daim", ["--policy.daim.mixer=daim", *args])
    chosen = ["--policy.daim.authority_rise_s=0.25", "--policy.daim.slip_margin_m=0.02"]  # session 12's constants
    for mixer, flags in (("handover", []), ("guarded", []), ("anchored", chosen)):
        _, rows = _lerobot_eval(saved_dp_u3r, tmp_path / mixer, [f"--policy.daim.mixer={mixer}", *flags, *args])
        assert [r["seed"] for r in rows if r["step"] == 0] == [SEED, SEED + 1]
        n = min(len(rows), len(daim), 5)  # the first steps: the object is still flying towards the hand
        np.testing.assert_array_equal(_stack(rows[:n], "executed"), _stack(daim[:n], "executed"))


def test_adaptive_runs_one_arm_per_episode_through_lerobot_eval(saved_dp_u3r, tmp_path):
    """``--policy.daim.mixer=adaptive`` with the arms ``none|teleop`` (draccus fields of the policy's DAIMConfig):
    each of the two episodes runs one arm from its first step to its last, the operator's reference exactly
    (``teleop``) or the policy's own action (``none``), and a rerun draws the same arms. ``arm_seed=3`` draws
    ``teleop`` first and ``none`` second whatever the first episode's outcome (``ThompsonArms(2, 3)``)."""
    from lerobot_telecatch.daim.adaptive_arms import ThompsonArms

    for outcome in (True, False):
        bandit = ThompsonArms(2, seed=3)
        first = bandit.choose(0.02)
        bandit.update(first, [outcome])
        assert (first, bandit.choose(0.02)) == (1, 0)
    args = ["--policy.daim.mixer=adaptive", "--policy.daim.arms=none|teleop", "--policy.daim.arm_seed=3",
            "--policy.n_action_steps=1"]
    _, rows = _lerobot_eval(saved_dp_u3r, tmp_path / "adaptive", args)
    _, again = _lerobot_eval(saved_dp_u3r, tmp_path / "adaptive_again", args)
    arms = []
    for episode in sorted({r["episode"] for r in rows if r["step"] == 0 and r["seed"] is not None}):
        steps = [r for r in rows if r["episode"] == episode and r["reference_valid"]]
        followed = np.abs(_stack(steps, "sent") - _stack(steps, "reference")).max(axis=1) < 1e-5  # alpha = 1
        assert followed.all() or not followed.any(), f"episode {episode} mixed its arms"
        arms.append("teleop" if followed.all() else "none")
    assert arms == ["teleop", "none"]
    np.testing.assert_array_equal(_stack(rows, "executed"), _stack(again, "executed"))
