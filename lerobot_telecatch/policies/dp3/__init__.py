"""DP3 baseline (3D Diffusion Policy encoder on LeRobot's diffusion policy)."""
from .configuration_dp3 import DP3Config

__all__ = ["DP3Config"]
