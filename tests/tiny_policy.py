"""A small LeRobot ``diffusion`` policy with random weights, for the DAIM tests and the DAIM overhead bench
(``bench/bench_daim.py`` imports it from here). No checkpoint and no download: ``pretrained_backbone_weights=None``,
state + environment-state inputs.
"""
from __future__ import annotations


def tiny_diffusion_config(state_dim: int = 30, env_dim: int = 31, action_dim: int = 26, horizon: int = 16,
                          n_action_steps: int = 8, n_obs_steps: int = 2, num_inference_steps: int = 10,
                          scheduler: str = "DDIM", down_dims: tuple[int, ...] = (32, 64)):
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

    return DiffusionConfig(
        input_features={"observation.state": PolicyFeature(FeatureType.STATE, (state_dim,)),
                        "observation.environment_state": PolicyFeature(FeatureType.ENV, (env_dim,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (action_dim,))},
        horizon=horizon, n_action_steps=n_action_steps, n_obs_steps=n_obs_steps, down_dims=down_dims,
        diffusion_step_embed_dim=32, num_inference_steps=num_inference_steps, noise_scheduler_type=scheduler,
        pretrained_backbone_weights=None, device="cpu")


def tiny_diffusion_policy(seed: int = 0, **kwargs):
    import torch
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    torch.manual_seed(seed)
    policy = DiffusionPolicy(tiny_diffusion_config(**kwargs))
    policy.eval()
    return policy
