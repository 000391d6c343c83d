"""DP-U3R: Diffusion Policy with Unsupervised 3D Representation (Tele-Catch, Eqs. 6-10)."""
from .configuration_dp_u3r import DPU3RConfig

__all__ = ["DPU3RConfig"]
