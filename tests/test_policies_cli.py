"""The real LeRobot CLIs with our policy type: `lerobot-train --policy.type=dp_u3r` for a few steps on a
real dataset (no plugin flag: LeRobot's plugin discovery registers the type), then `lerobot-eval` of
that checkpoint on the telecatch env for 2 episodes. Each CLI start costs ~10-15 s of imports (the pair
~27 s on the quiet 2-core VM): part of the default suite, as the real CLIs are what users run."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


def _run(args: list[str], timeout: int = 240) -> str:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    return out


@pytest.mark.parametrize("policy_type", ["dp_u3r"])
def test_lerobot_train_then_eval(policy_type, policy_dataset_root, tmp_path):
    out_dir = tmp_path / "train"
    log = _run([str(BIN / "lerobot-train"), f"--policy.type={policy_type}", "--dataset.repo_id=telecatch/policy-test",
                f"--dataset.root={policy_dataset_root}", "--steps=2", "--batch_size=2", "--num_workers=0",
                "--log_freq=1", "--save_freq=2", f"--output_dir={out_dir}", "--policy.push_to_hub=false",
                "--wandb.enable=false", "--policy.device=cpu"])
    assert "loss_noise:" in log and "loss_recon:" in log  # both loss parts logged by lerobot-train
    ckpt = out_dir / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((ckpt / "config.json").read_text())["type"] == policy_type
    assert (ckpt / "model.safetensors").exists() and (ckpt / "policy_preprocessor.json").exists()
    eval_dir = tmp_path / "eval"
    _run([str(BIN / "lerobot-eval"), f"--policy.path={ckpt}", "--env.type=telecatch", "--eval.n_episodes=2",
          "--eval.batch_size=1", f"--output_dir={eval_dir}", "--policy.device=cpu"])
    info = json.loads((eval_dir / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2
