"""Latency of one action chunk (``predict_action_chunk``: encoder + all DDIM steps) for the three
policies built with the same UNet, schedule and horizon. Used by ``bench/bench_policies.py`` and the tests.

Measuring on a shared CPU: every call is timed by wall clock *and* by this thread's CPU time
(``time.thread_time``, which excludes the time the OS gives to other processes), and ``interleaved_latency``
alternates the candidates call by call, so a busy machine biases none of them.
"""
from __future__ import annotations

import json
import statistics
import time
import types
from dataclasses import dataclass
from pathlib import Path

import torch

from lerobot.configs import FeatureType, PolicyFeature

from ..core.keys import ACTION, OBS_ENV_STATE, OBS_POINT_CLOUD, OBS_STATE
from ..core.resources import config_path
from .fast_unet import fast_conditional_sample

SHARED_FIELDS = ("n_obs_steps", "horizon", "n_action_steps", "drop_n_last_frames", "down_dims", "kernel_size",
                 "n_groups", "diffusion_step_embed_dim", "use_film_scale_modulation", "noise_scheduler_type",
                 "num_train_timesteps", "num_inference_steps", "beta_schedule", "prediction_type",
                 "clip_sample", "clip_sample_range")
POLICY_CONFIG_FILES = {"DP": "diffusion.json", "DP3": "dp3.json", "DP-U3R": "dp_u3r.json"}
TUPLE_FIELDS = ("down_dims", "point_mlp_dims")


def telecatch_features(state_dim: int = 30, env_dim: int = 31, action_dim: int = 26, n_points: int = 1300,
                       point_cloud: bool = True):
    """(input_features, output_features) of our datasets, as ``make_policy`` derives them."""
    inputs = {OBS_STATE: PolicyFeature(FeatureType.STATE, (state_dim,)),
              OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (env_dim,))}
    if point_cloud:
        inputs[OBS_POINT_CLOUD] = PolicyFeature(FeatureType.STATE, (n_points, 3))
    return inputs, {ACTION: PolicyFeature(FeatureType.ACTION, (action_dim,))}


def shipped_policy_fields(config_dir: str | Path | None = None) -> dict[str, dict]:
    """The ``policy`` sections of ``configs/policies/{diffusion,dp3,dp_u3r}.json`` (lists as tuples, minus
    ``type``), keyed DP / DP3 / DP-U3R. ``config_dir``: default the shipped ``configs/policies``."""
    folder = Path(config_dir) if config_dir is not None else config_path("configs/policies")
    out = {}
    for name, fname in POLICY_CONFIG_FILES.items():
        fields = dict(json.loads((folder / fname).read_text())["policy"])
        fields.pop("type", None)
        out[name] = {k: tuple(v) if k in TUPLE_FIELDS and v is not None else v for k, v in fields.items()}
    return out


def make_policies(down_dims=None, point_mlp_dims=None, per_policy: dict[str, dict] | None = None,
                  **overrides) -> dict[str, torch.nn.Module]:
    """DP (LeRobot ``diffusion``, state + env state), DP3 and DP-U3R with identical diffusion settings,
    randomly initialised, in eval mode.

    The UNet / schedule (``SHARED_FIELDS``) come from the DP-U3R config (dataclass defaults, then
    ``per_policy["DP-U3R"]``, then ``down_dims`` / ``overrides``) and are copied to the other two;
    ``point_mlp_dims`` goes to both point-cloud encoders; ``per_policy[name]`` adds the remaining fields
    of each policy (e.g. ``shipped_policy_fields``). ``fast_inference`` / ``cache_frame_features`` in
    ``overrides`` apply to DP3 too."""
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    from .dp3.configuration_dp3 import DP3Config
    from .dp3.modeling_dp3 import DP3Policy
    from .dp_u3r.configuration_dp_u3r import DPU3RConfig
    from .dp_u3r.modeling_dp_u3r import DPU3RPolicy

    per_policy = per_policy or {}

    def own_fields(name, cls):
        names = set(cls.__dataclass_fields__)
        return {k: v for k, v in per_policy.get(name, {}).items()
                if k in names and k not in SHARED_FIELDS and k not in ("device", "input_features",
                                                                       "output_features")}

    u3r_kwargs = {k: v for k, v in per_policy.get("DP-U3R", {}).items() if k in SHARED_FIELDS}
    u3r_kwargs.update(own_fields("DP-U3R", DPU3RConfig))
    if down_dims is not None:
        u3r_kwargs["down_dims"] = tuple(down_dims)
    if point_mlp_dims is not None:
        u3r_kwargs["point_mlp_dims"] = tuple(point_mlp_dims)
    u3r_kwargs.update(overrides)
    u3r_cfg = DPU3RConfig(device="cpu", **u3r_kwargs)
    shared = {f: getattr(u3r_cfg, f) for f in SHARED_FIELDS}
    pc_in, out = telecatch_features()
    dp_in, _ = telecatch_features(point_cloud=False)
    dp_cfg = DiffusionConfig(**{**own_fields("DP", DiffusionConfig), **shared, "pretrained_backbone_weights": None},
                             device="cpu", input_features=dp_in, output_features=out)
    dp3_kwargs = {**own_fields("DP3", DP3Config), **shared, "fast_inference": u3r_cfg.fast_inference,
                  "cache_frame_features": u3r_cfg.cache_frame_features}
    if point_mlp_dims is not None:
        dp3_kwargs["point_mlp_dims"] = tuple(point_mlp_dims)
    dp3_cfg = DP3Config(**dp3_kwargs, device="cpu", input_features=pc_in, output_features=out)
    u3r_cfg.input_features, u3r_cfg.output_features = pc_in, out
    return {"DP": DiffusionPolicy(dp_cfg).eval(), "DP3": DP3Policy(dp3_cfg).eval(),
            "DP-U3R": DPU3RPolicy(u3r_cfg).eval()}


def use_fast_sampling(policy) -> None:
    """Give a stock LeRobot DiffusionPolicy the same fast no-grad sampling path as dp_u3r / dp3."""
    model = policy.diffusion

    def conditional_sample(self, batch_size, global_cond=None, generator=None, noise=None):
        if self.training or torch.is_grad_enabled():
            return type(self).conditional_sample(self, batch_size, global_cond=global_cond, generator=generator,
                                                 noise=noise)
        return fast_conditional_sample(self, batch_size, global_cond, generator=generator, noise=noise)

    model.conditional_sample = types.MethodType(conditional_sample, model)


def chunk_inputs(policy, batch_size: int = 1, seed: int = 0) -> dict[str, torch.Tensor]:
    """A normalised observation batch (B, n_obs_steps, ...) for ``predict_action_chunk``."""
    g = torch.Generator().manual_seed(seed)
    t = policy.config.n_obs_steps
    return {k: torch.rand((batch_size, t, *ft.shape), generator=g) * 2 - 1
            for k, ft in policy.config.input_features.items()}


def param_count(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


@dataclass
class Latency:
    median_ms: float
    p90_ms: float
    min_ms: float
    n: int
    cpu_median_ms: float | None = None  # this thread's CPU time (excludes time lost to other processes)
    cpu_min_ms: float | None = None


def _summary(wall: list[float], cpu: list[float]) -> Latency:
    wall, cpu = sorted(wall), sorted(cpu)
    return Latency(statistics.median(wall), wall[int(0.9 * (len(wall) - 1))], wall[0], len(wall),
                   statistics.median(cpu), cpu[0])


def chunk_latency(policy, batch, n_warmup: int = 5, n_iter: int = 30) -> Latency:
    """Wall / CPU time of ``policy.predict_action_chunk(batch)`` (offline mode: empty queues). ``batch``
    may be a list of batches, used in turn (distinct observations, so no frame feature is reused)."""
    return interleaved_latency({"p": (policy, batch)}, n_warmup=n_warmup, n_iter=n_iter)["p"]


def distinct_inputs(policy, n: int = 4, batch_size: int = 1, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    """``n`` observation batches with all frames different (every chunk must encode all its frames)."""
    return [chunk_inputs(policy, batch_size=batch_size, seed=seed + i) for i in range(n)]


def interleaved_latency(cases: dict[str, tuple], n_warmup: int = 3, n_iter: int = 30) -> dict[str, Latency]:
    """``chunk_latency`` of several (policy, batch or list of batches) cases, alternating them call by call."""
    for policy, _ in cases.values():
        policy.eval()
        policy.reset()
    batches = {k: b if isinstance(b, list) else [b] for k, (_, b) in cases.items()}
    wall: dict[str, list[float]] = {k: [] for k in cases}
    cpu: dict[str, list[float]] = {k: [] for k in cases}
    with torch.inference_mode():
        for i in range(n_warmup + n_iter):
            for name, (policy, _) in cases.items():
                batch = batches[name][i % len(batches[name])]
                start, start_cpu = time.perf_counter(), time.thread_time()
                policy.predict_action_chunk(batch)
                if i >= n_warmup:
                    cpu[name].append((time.thread_time() - start_cpu) * 1e3)
                    wall[name].append((time.perf_counter() - start) * 1e3)
    return {k: _summary(wall[k], cpu[k]) for k in cases}


def online_latency(cases: dict[str, object], n_chunks: int = 10, n_warmup_chunks: int = 1,
                   seed: int = 0) -> dict[str, dict[str, Latency]]:
    """``select_action`` on a stream of distinct single frames (as ``lerobot-eval`` feeds them), policies
    alternating tick by tick: the latency of the ticks that compute a chunk ("chunk_tick") and of the
    other ticks ("other_ticks", which include the next chunk's prefetched frame encoding)."""
    n_ticks = {}
    for name, policy in cases.items():
        policy.eval()
        policy.reset()
        n_ticks[name] = policy.config.n_action_steps
    total = (n_chunks + n_warmup_chunks) * max(n_ticks.values())
    frames = {}
    for name, policy in cases.items():
        g = torch.Generator().manual_seed(seed)
        frames[name] = [{k: torch.rand((1, *ft.shape), generator=g) * 2 - 1
                         for k, ft in policy.config.input_features.items()} for _ in range(total)]
    samples = {name: {"chunk_tick": ([], []), "other_ticks": ([], [])} for name in cases}
    with torch.inference_mode():
        for i in range(total):
            for name, policy in cases.items():
                kind = "chunk_tick" if i % n_ticks[name] == 0 else "other_ticks"
                start, start_cpu = time.perf_counter(), time.thread_time()
                policy.select_action(frames[name][i])
                if i >= n_warmup_chunks * n_ticks[name]:
                    samples[name][kind][0].append((time.perf_counter() - start) * 1e3)
                    samples[name][kind][1].append((time.thread_time() - start_cpu) * 1e3)
    return {name: {k: _summary(*v) for k, v in kinds.items() if v[0]} for name, kinds in samples.items()}
