"""PPO settings: the paper's Appendix table, with the env count and rollout length sized for a CPU.

``distribution`` picks the actor's output distribution: ``gaussian`` (the paper's; its mean is unbounded and
the env clips the action to [-1, 1], so a mean that drifts past a bound gives bang-bang actions) or ``beta``
(rsl-rl's ``BetaDistribution`` on [-1, 1]: samples and the deterministic mean stay strictly inside the
bounds; ``init_noise_std`` does not apply to it). The exported expert records which (``expert.json``).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field


DISTRIBUTIONS = {"gaussian": "GaussianDistribution", "beta": "BetaDistribution"}  # ppo.distribution -> rsl-rl


@dataclass
class PPOConfig:
    actor_hidden_dims: tuple[int, ...] = (1024, 1024, 512)   # paper
    critic_hidden_dims: tuple[int, ...] = (1024, 1024, 512)  # paper
    activation: str = "elu"                                   # paper
    init_noise_std: float = 0.8                               # paper (gaussian only)
    distribution: str = "gaussian"                            # gaussian (paper) | beta (bounded, ours)
    obs_normalization: bool = True
    num_learning_epochs: int = 5                              # paper
    num_mini_batches: int = 4                                 # paper
    learning_rate: float = 3e-4                               # paper
    schedule: str = "adaptive"                                # paper
    desired_kl: float = 0.016                                 # paper
    clip_param: float = 0.2                                   # paper
    entropy_coef: float = 0.0                                 # paper
    gamma: float = 0.96                                       # paper
    lam: float = 0.95                                         # paper
    max_grad_norm: float = 1.0                                # paper
    value_loss_coef: float = 1.0
    num_steps_per_env: int = 16    # paper: 8 with 8192 GPU envs; here fewer envs, longer rollouts
    save_interval: int = 50

    def to_rsl_rl(self) -> dict:
        actor = {"class_name": "MLPModel", "hidden_dims": list(self.actor_hidden_dims), "activation": self.activation,
                 "obs_normalization": self.obs_normalization, "distribution_cfg": self.distribution_cfg()}
        critic = {"class_name": "MLPModel", "hidden_dims": list(self.critic_hidden_dims), "activation": self.activation,
                  "obs_normalization": self.obs_normalization}
        algorithm = {"class_name": "PPO", "num_learning_epochs": self.num_learning_epochs,
                     "num_mini_batches": self.num_mini_batches, "learning_rate": self.learning_rate,
                     "schedule": self.schedule, "desired_kl": self.desired_kl, "clip_param": self.clip_param,
                     "entropy_coef": self.entropy_coef, "gamma": self.gamma, "lam": self.lam,
                     "max_grad_norm": self.max_grad_norm, "value_loss_coef": self.value_loss_coef}
        return {"num_steps_per_env": self.num_steps_per_env, "save_interval": self.save_interval,
                "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
                "actor": actor, "critic": critic, "algorithm": algorithm, "logger": "tensorboard"}

    def distribution_cfg(self) -> dict:
        """rsl-rl's ``distribution_cfg`` of the actor."""
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(f"ppo.distribution={self.distribution!r}; expected one of {sorted(DISTRIBUTIONS)}")
        cfg = {"class_name": DISTRIBUTIONS[self.distribution]}
        if self.distribution == "gaussian":
            cfg["init_std"] = self.init_noise_std
        return cfg

    def as_dict(self) -> dict:
        return asdict(self)
