"""The DP-U3R policies shipped in the package (``lerobot_telecatch/checkpoints/dp_u3r_<hand>``): small,
documented, loaded by LeRobot's own ``from_pretrained``, and run by the real ``lerobot-eval`` and
``telecatch eval-teleop`` right after install, with no training."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

import lerobot_telecatch.plugins  # noqa: F401  (registers dp_u3r as LeRobot's CLIs do)
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot_telecatch.core.resources import package_file, resolve_policy_path, shipped_policy_names

BIN = Path(sys.executable).parent
SHIPPED = {"dp_u3r_shadow": "shadow", "dp_u3r_linker16": "linker16", "dp_u3r_shadow_beta": "shadow",
           "dp_u3r_linker16_beta": "linker16"}  # name -> hand


def _folder(name: str) -> Path:
    return package_file(f"checkpoints/{name}")


def test_shipped_policies_are_listed_small_and_documented():
    assert set(SHIPPED) <= set(shipped_policy_names())
    for name in shipped_policy_names():
        folder = _folder(name)
        size_mb = sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 2 ** 20
        assert size_mb <= 10, f"{name}: {size_mb:.1f} MB"
        card = (folder / "README.md").read_text()
        assert "lerobot-train" in card and "Wilson" in card, name   # training command, evaluation table
        assert json.loads((folder / "config.json").read_text())["type"] == "dp_u3r"


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_policy_loads_through_lerobots_from_pretrained(name, one_torch_thread):
    folder = _folder(name)
    policy = get_policy_class("dp_u3r").from_pretrained(str(folder))
    weights = load_file(folder / "model.safetensors")                      # read independently of LeRobot
    state = policy.state_dict()
    assert set(weights) <= set(state)
    for key, value in weights.items():
        assert torch.equal(state[key], value), key
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(folder))
    n_points = policy.config.num_points
    obs = {"observation.state": torch.zeros(1, policy.config.robot_state_feature.shape[0]),
           "observation.environment_state": torch.zeros(1, policy.config.env_state_feature.shape[0]),
           "observation.point_cloud": torch.rand(1, n_points, 3) * 0.2}
    policy.eval()
    action = post(policy.select_action(pre(obs)))
    assert action.shape == (1, policy.config.action_feature.shape[0]) and torch.isfinite(action).all()


def test_a_shipped_policy_is_found_by_name_and_a_bad_name_or_folder_is_refused(tmp_path):
    assert resolve_policy_path("dp_u3r_shadow") == _folder("dp_u3r_shadow")
    assert resolve_policy_path(_folder("dp_u3r_linker16")) == _folder("dp_u3r_linker16")  # a path as given
    with pytest.raises(ValueError, match=r"`policies.DP-U3R`='dp_u3r_nohand'.*dp_u3r_shadow"):
        resolve_policy_path("dp_u3r_nohand", field="policies.DP-U3R")
    with pytest.raises(ValueError, match=r"`policy_path`=.*no config.json"):
        resolve_policy_path(tmp_path, field="policy_path")
    with pytest.raises(ValueError, match=r"`policies.a \(b`=None.*quote the label"):  # '{a (b, c): x}' parsed
        resolve_policy_path(None, field="policies.a (b")


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(HF_HUB_OFFLINE="1", OMP_NUM_THREADS="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    return env


def test_lerobot_eval_runs_the_shipped_policy(tmp_path):
    folder = subprocess.run([str(BIN / "telecatch"), "list", "--checkpoint=dp_u3r_shadow"], capture_output=True,
                            text=True, timeout=120, env=_env(), check=True).stdout.strip()
    assert Path(folder) == _folder("dp_u3r_shadow")
    out = tmp_path / "eval"
    cmd = [str(BIN / "lerobot-eval"), f"--policy.path={folder}", "--env.type=telecatch", "--env.object=ball",
           "--eval.n_episodes=2", "--eval.batch_size=1", "--policy.device=cpu", f"--output_dir={out}", "--seed=0"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=_env(), cwd=tmp_path)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2


def test_eval_teleop_runs_the_shipped_policy_by_name(tmp_path):
    out = tmp_path / "teleop"
    cmd = [str(BIN / "telecatch"), "eval-teleop", "--objects=[ball]", "--trials=1", "--include_baselines=false",
           "--policies={DP-U3R: dp_u3r_shadow}", f"--out={out}", "--plot=false", "--progress=false"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=_env(), cwd=tmp_path)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    methods = json.loads((out / "results.json").read_text())["methods"]
    assert {"Tele-Pure", "policy:DP-U3R", "Tele-Catch(DP-U3R)"} <= set(methods)
