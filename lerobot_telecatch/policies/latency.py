"""Latency of one action chunk (``predict_action_chunk``: encoder + all DDIM steps) for the three
policies built with the same UNet, schedule and horizon. Used by ``bench/bench_policies.py``."""
from __future__ import annotations

import statistics
import time
import types
from dataclasses import dataclass

import torch

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from .fast_unet import fast_conditional_sample
from .pointcloud_diffusion import OBS_POINT_CLOUD

SHARED_FIELDS = ("n_obs_steps", "horizon", "n_action_steps", "drop_n_last_frames", "down_dims", "kernel_size",
                 "n_groups", "diffusion_step_embed_dim", "use_film_scale_modulation", "noise_scheduler_type",
                 "num_train_timesteps", "num_inference_steps", "beta_schedule", "prediction_type",
                 "clip_sample", "clip_sample_range")


def telecatch_features(state_dim: int = 30, env_dim: int = 31, action_dim: int = 26, n_points: int = 1300,
                       point_cloud: bool = True):
    """(input_features, output_features) of our datasets, as ``make_policy`` derives them."""
    inputs = {OBS_STATE: PolicyFeature(FeatureType.STATE, (state_dim,)),
              OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (env_dim,))}
    if point_cloud:
        inputs[OBS_POINT_CLOUD] = PolicyFeature(FeatureType.STATE, (n_points, 3))
    return inputs, {ACTION: PolicyFeature(FeatureType.ACTION, (action_dim,))}


def make_policies(down_dims=(64, 128, 256), **overrides) -> dict[str, torch.nn.Module]:
    """DP (LeRobot ``diffusion``, state + env state), DP3 and DP-U3R with identical diffusion settings,
    randomly initialised, in eval mode."""
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    from .dp3.configuration_dp3 import DP3Config
    from .dp3.modeling_dp3 import DP3Policy
    from .dp_u3r.configuration_dp_u3r import DPU3RConfig
    from .dp_u3r.modeling_dp_u3r import DPU3RPolicy

    u3r_cfg = DPU3RConfig(down_dims=tuple(down_dims), device="cpu", **overrides)
    shared = {f: getattr(u3r_cfg, f) for f in SHARED_FIELDS}
    pc_in, out = telecatch_features()
    dp_in, _ = telecatch_features(point_cloud=False)
    dp_cfg = DiffusionConfig(**shared, pretrained_backbone_weights=None, device="cpu",
                             input_features=dp_in, output_features=out)
    dp3_cfg = DP3Config(**shared, device="cpu", input_features=pc_in, output_features=out,
                        fast_inference=u3r_cfg.fast_inference)
    u3r_cfg.input_features, u3r_cfg.output_features = pc_in, out
    return {"DP": DiffusionPolicy(dp_cfg).eval(), "DP3": DP3Policy(dp3_cfg).eval(),
            "DP-U3R": DPU3RPolicy(u3r_cfg).eval()}


def use_fast_sampling(policy) -> None:
    """Give a stock LeRobot DiffusionPolicy the same fast no-grad sampling path as dp_u3r / dp3."""
    model = policy.diffusion

    def conditional_sample(self, batch_size, global_cond=None, generator=None, noise=None):
        return fast_conditional_sample(self, batch_size, global_cond, generator=generator, noise=noise)

    model.conditional_sample = types.MethodType(conditional_sample, model)


def chunk_inputs(policy, batch_size: int = 1, seed: int = 0) -> dict[str, torch.Tensor]:
    """A normalised observation batch (B, n_obs_steps, ...) for ``predict_action_chunk``."""
    g = torch.Generator().manual_seed(seed)
    t = policy.config.n_obs_steps
    return {k: torch.rand((batch_size, t, *ft.shape), generator=g) * 2 - 1
            for k, ft in policy.config.input_features.items()}


@dataclass
class Latency:
    median_ms: float
    p90_ms: float
    min_ms: float
    n: int


def chunk_latency(policy, batch: dict[str, torch.Tensor], n_warmup: int = 5, n_iter: int = 30) -> Latency:
    """Wall time of ``policy.predict_action_chunk(batch)`` (offline mode: empty queues)."""
    policy.eval()
    policy.reset()
    times = []
    with torch.inference_mode():
        for i in range(n_warmup + n_iter):
            start = time.perf_counter()
            policy.predict_action_chunk(batch)
            if i >= n_warmup:
                times.append((time.perf_counter() - start) * 1e3)
    times.sort()
    return Latency(statistics.median(times), times[int(0.9 * (len(times) - 1))], times[0], len(times))
