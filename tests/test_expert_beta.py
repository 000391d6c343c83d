"""A bounded expert (``--ppo.distribution=beta``): rsl-rl's BetaDistribution, exported and run by the project.

The exported ``ExpertPolicy`` must give exactly what rsl-rl's own actor gives as its deterministic output
(the Beta's mean on [-1, 1]), strictly inside the bounds, and a real ``telecatch train-rl`` run must write a
``distribution: beta`` expert that the collector's loader runs.
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
import torch


def _tiny_beta_actor(obs_dim: int, n_actions: int):
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    torch.manual_seed(0)
    obs = TensorDict({"policy": torch.zeros(1, obs_dim)}, batch_size=[1])
    actor = MLPModel(obs, {"actor": ["policy"]}, "actor", n_actions, hidden_dims=[16, 16], activation="elu",
                     obs_normalization=True, distribution_cfg={"class_name": "BetaDistribution"})
    with torch.no_grad():  # non-trivial weights and normaliser, so alpha and beta differ per output
        for p in actor.mlp.parameters():
            p.normal_(0.0, 1.5)
        actor.obs_normalizer._mean.normal_()
        actor.obs_normalizer._std.uniform_(0.5, 2.0)
    return actor


def test_exported_beta_expert_equals_rsl_rls_deterministic_output(tmp_path):
    from tensordict import TensorDict

    from lerobot_telecatch.expert.checkpoint import ExpertMeta, ExpertPolicy, export_actor

    obs_dim, n_actions = 9, 4
    actor = _tiny_beta_actor(obs_dim, n_actions)
    meta = ExpertMeta(hand="shadow", objects=["ball"], obs_dim=obs_dim, num_actions=n_actions, hidden_dims=[16, 16],
                      activation="elu", train={"command": "tests"}, distribution="beta")
    export_actor(actor, meta, tmp_path / "expert")
    expert = ExpertPolicy.load(tmp_path / "expert")
    x = torch.randn(64, obs_dim) * 3.0
    with torch.no_grad():
        ref = actor(TensorDict({"policy": x}, batch_size=[64]), stochastic_output=False)  # (64, A), rsl-rl's mean
    ours = expert(x)
    # rsl-rl's normaliser divides by (std + 1e-2) as the export does; float32 rounding only
    assert ours.shape == (64, n_actions) and torch.allclose(ours, ref, atol=1e-5)
    assert float(ours.abs().max()) < 1.0 and float(ours.std()) > 0.05   # inside the bounds, not constant
    assert json.loads((tmp_path / "expert" / "expert.json").read_text())["distribution"] == "beta"


def test_distribution_setting_maps_to_rsl_rl_and_rejects_unknown_names():
    from lerobot_telecatch.expert.ppo_config import PPOConfig

    assert PPOConfig().to_rsl_rl()["actor"]["distribution_cfg"] == {"class_name": "GaussianDistribution",
                                                                    "init_std": 0.8}
    assert PPOConfig(distribution="beta").to_rsl_rl()["actor"]["distribution_cfg"] == {"class_name": "BetaDistribution"}
    with pytest.raises(ValueError, match="ppo.distribution='tanh'; expected one of"):
        PPOConfig(distribution="tanh").to_rsl_rl()


def test_old_expert_json_without_distribution_loads_as_gaussian():
    from lerobot_telecatch.core.resources import package_file
    from lerobot_telecatch.expert.checkpoint import ExpertPolicy

    folder = package_file("checkpoints/expert_shadow")   # written before `distribution` existed
    expert = ExpertPolicy.load(folder)
    assert "distribution" not in json.loads((folder / "expert.json").read_text())
    assert expert.meta.distribution == "gaussian" and expert.meta.mlp_outputs == expert.meta.num_actions


def test_train_rl_writes_a_beta_expert_the_collector_runs(tmp_path):
    from lerobot_telecatch.expert.checkpoint import ExpertPolicy

    out = tmp_path / "ppo"
    run = subprocess.run([sys.executable, "-m", "lerobot_telecatch.cli", "train-rl", "--objects=[ball]",
                          "--num_envs=4", "--iterations=2", "--eval_every=1", "--eval_episodes=1",
                          "--ppo.num_steps_per_env=8", "--ppo.actor_hidden_dims=[32]", "--ppo.critic_hidden_dims=[32]",
                          "--ppo.distribution=beta", f"--out={out}"], capture_output=True, text=True, timeout=600,
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    meta = json.loads((out / "expert" / "expert.json").read_text())
    assert meta["distribution"] == "beta" and meta["train"]["config"]["ppo"]["distribution"] == "beta"
    expert = ExpertPolicy.load(out / "expert")
    a = expert.act(torch.randn(8, meta["obs_dim"]).numpy())
    assert a.shape == (8, meta["num_actions"]) and abs(a).max() < 1.0
