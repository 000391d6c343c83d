"""Which frame the point-cloud encoder reads its cloud in (``cloud_frame`` on the policy config).

- ``world`` (default, every checkpoint before the field): the cloud as the camera gives it, in the world frame.
- ``palm`` (ours, issue 14): the cloud translated so that the palm is at the origin. A catch needs where the
  object is *relative to the hand*; a shared per-point MLP with a max-pool is not translation-invariant, so
  in the world frame it must learn that geometry at every place the hand goes. The palm's position is
  proprioception (forward kinematics of the robot's own joints), present in ``observation.environment_state``
  in every ``object_state`` setting (``lerobot_env_telecatch/object_state.py``); no privileged input is added.

The policy sees both inputs normalised (LeRobot's processor, before the model): the cloud per axis and the
environment state per dimension, each ``x_n = scale * x + offset`` (MIN_MAX: scale = 2 / (max - min),
offset = -2 min / (max - min) - 1; MEAN_STD: 1 / std, -mean / std). ``palm_in_cloud_units`` maps the palm
from the environment state's units to the cloud's, and the palm-frame cloud is ``cloud_n - palm_c`` =
``scale_cloud * (cloud - palm)`` in metres: translated, with the cloud's own per-axis scale. The four
(3,) affine maps are buffers of ``PalmFrame`` (saved in the checkpoint), set from the dataset's statistics
when the policy is built for training.
"""
from __future__ import annotations

import torch
from torch import Tensor, nn

CLOUD_FRAMES = ("world", "palm")
PALM_NAMES = ("palm_pos_x", "palm_pos_y", "palm_pos_z")


def check_cloud_frame(frame: str) -> str:
    if frame not in CLOUD_FRAMES:
        raise ValueError(f"--policy.cloud_frame={frame!r}; expected one of {CLOUD_FRAMES}")
    return frame


def palm_state_index(env_state_dim: int) -> int:
    """Where ``palm_pos_x`` sits in an ``environment_state`` of this size (the env's layouts: 31 privileged,
    24 tracked, 18 none; ``env_state_names``); one clear error for any other size."""
    from lerobot_env_telecatch.object_state import OBJECT_STATE_MODES, env_state_names

    from .runtime import setting_of_size

    setting = setting_of_size(env_state_dim)
    if setting is None:
        sizes = sorted(len(env_state_names(m)) for m in OBJECT_STATE_MODES)
        raise ValueError(f"--policy.cloud_frame=palm reads the palm from observation.environment_state, whose "
                         f"size {env_state_dim} is none of the env's layouts {sizes}")
    names = env_state_names(setting)
    start = names.index(PALM_NAMES[0])
    assert tuple(names[start:start + 3]) == PALM_NAMES
    return start


def affine_of(stats: dict, mode: str, field: str) -> tuple[Tensor, Tensor]:
    """(scale, offset) of LeRobot's normalisation of one feature, ``x_n = scale * x + offset``, as float64."""
    if mode == "MIN_MAX":
        lo, hi = (torch.as_tensor(stats[k], dtype=torch.float64) for k in ("min", "max"))
        denom = torch.where(hi - lo == 0, torch.full_like(hi, 1e-8), hi - lo)
        return 2.0 / denom, -2.0 * lo / denom - 1.0
    if mode == "MEAN_STD":
        mean, std = (torch.as_tensor(stats[k], dtype=torch.float64) for k in ("mean", "std"))
        std = std + 1e-8
        return 1.0 / std, -mean / std
    raise ValueError(f"--policy.cloud_frame=palm: {field} is normalised with {mode}; expected MIN_MAX or MEAN_STD")


def palm_in_cloud_units(palm_n: Tensor, palm_affine: tuple[Tensor, Tensor],
                        cloud_affine: tuple[Tensor, Tensor]) -> Tensor:
    """(..., 3) the palm in the environment state's normalised units -> the same point in the cloud's."""
    (s_p, o_p), (s_c, o_c) = palm_affine, cloud_affine
    return s_c * ((palm_n - o_p) / s_p) + o_c


class PalmFrame(nn.Module):
    """(B, T, N, 3) normalised cloud, (B, T, D) normalised environment state -> the cloud in the palm frame,
    ``cloud_n - palm_c`` (see the module doc). The affine maps start as NaN and are set by ``set_stats``
    (training) or loaded with the checkpoint; a forward pass without them fails with a clear error."""

    def __init__(self, palm_index: int):
        super().__init__()
        self.palm_index = palm_index
        for name in ("palm_scale", "palm_offset", "cloud_scale", "cloud_offset"):
            self.register_buffer(name, torch.full((3,), float("nan")))

    def set_stats(self, cloud_stats: dict, cloud_mode: str, env_stats: dict, env_mode: str) -> None:
        cloud = affine_of(cloud_stats, cloud_mode, "observation.point_cloud")
        env = affine_of(env_stats, env_mode, "observation.environment_state")
        i = self.palm_index
        if cloud[0].numel() != 3:
            raise ValueError(f"--policy.cloud_frame=palm expects per-axis cloud statistics (3 values); got "
                             f"shape {tuple(cloud[0].shape)}")
        for name, value in (("palm_scale", env[0][i:i + 3]), ("palm_offset", env[1][i:i + 3]),
                            ("cloud_scale", cloud[0].reshape(3)), ("cloud_offset", cloud[1].reshape(3))):
            getattr(self, name).copy_(value.float())

    def forward(self, cloud: Tensor, env_state: Tensor) -> Tensor:
        if bool(torch.isnan(self.cloud_scale).any()):
            raise RuntimeError("cloud_frame=palm: the normalisation statistics were never set (build the policy "
                               "with dataset_stats, or load a checkpoint that holds them)")
        palm_n = env_state[..., self.palm_index:self.palm_index + 3]                  # (B, T, 3)
        palm_c = palm_in_cloud_units(palm_n, (self.palm_scale, self.palm_offset),
                                     (self.cloud_scale, self.cloud_offset))
        return cloud - palm_c.unsqueeze(-2)                                           # (B, T, N, 3)


__all__ = ["CLOUD_FRAMES", "check_cloud_frame", "palm_state_index", "affine_of", "palm_in_cloud_units",
           "PalmFrame"]
