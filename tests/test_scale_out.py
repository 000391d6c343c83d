"""The scale-out path with existing engines, smoke-tested on one device: `accelerate launch` of the real
`lerobot-train` (one CPU process), rsl-rl's torchrun support for `telecatch train-rl` (one process), and
the rank / device rules of multi-GPU PPO."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_telecatch.expert.distributed import ProcessGroup, process_group_from_env, resolve_device

BIN = Path(sys.executable).parent


def _run(args: list[str], cwd: Path, timeout: int = 300) -> str:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    for key in ("WORLD_SIZE", "RANK", "LOCAL_RANK"):
        env.pop(key, None)
    proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env, cwd=cwd)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    return out


def test_process_group_and_device_rules():
    single = process_group_from_env({})
    assert single == ProcessGroup() and single.is_main and single.env_seed(5) == 5
    rank2 = process_group_from_env({"WORLD_SIZE": "4", "RANK": "2", "LOCAL_RANK": "2"})
    assert not rank2.is_main and rank2.env_seed(5) == 2005  # ranks collect different experience
    assert resolve_device("cpu", single) == "cpu"
    with pytest.raises(ValueError, match="device='tpu'"):
        resolve_device("tpu", single)
    import torch

    if not torch.cuda.is_available():
        assert resolve_device("auto", single) == "cpu"
        with pytest.raises(RuntimeError, match="one CUDA device per process"):
            resolve_device("cpu", rank2)


def test_accelerate_launch_of_lerobot_train_one_process(policy_dataset_root, tmp_path):
    out_dir = tmp_path / "train"
    log = _run([str(BIN / "accelerate"), "launch", "--num_processes=1", "--cpu", "--num_machines=1",
                "--mixed_precision=no", "--dynamo_backend=no", "-m", "lerobot.scripts.lerobot_train",
                "--policy.type=dp_u3r", "--dataset.repo_id=telecatch/policy-test",
                f"--dataset.root={policy_dataset_root}", "--steps=2", "--batch_size=2", "--num_workers=0",
                "--log_freq=1", "--save_freq=2", f"--output_dir={out_dir}", "--policy.push_to_hub=false",
                "--wandb.enable=false"], cwd=tmp_path)
    assert "loss_recon:" in log
    ckpt = out_dir / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((ckpt / "config.json").read_text())["type"] == "dp_u3r"


def test_torchrun_train_rl_one_process(tmp_path):
    out = tmp_path / "ppo"
    _run([str(BIN / "torchrun"), "--standalone", "--nproc_per_node=1", "-m", "lerobot_telecatch.cli", "train-rl",
          "--objects=[ball]", "--num_envs=4", "--iterations=2", "--eval_every=1", "--eval_episodes=1",
          "--ppo.num_steps_per_env=8", f"--out={out}", "--device=auto"], cwd=tmp_path)
    meta = json.loads((out / "expert" / "expert.json").read_text())
    assert meta["hand"] == "shadow" and meta["train"]["iterations"] >= 2
    assert (out / "expert" / "expert.safetensors").exists() and (out / "expert" / "training_curves.csv").exists()
