"""The offscreen renderer of ``TelecatchEnv.render`` (observations, point clouds included, need none)."""
from __future__ import annotations

import os

import mujoco


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """An offscreen renderer, or a RuntimeError that says how to get one.

    MuJoCo picks its GL backend from ``MUJOCO_GL`` when it is first imported; this package sets
    ``MUJOCO_GL=egl`` by default (see ``__init__``) unless the user chose one.
    """
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as err:  # noqa: BLE001
        raise RuntimeError(
            f"offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: {err}. Install EGL "
            "(Debian: libegl1) or OSMesa (libosmesa6) and set MUJOCO_GL=egl or MUJOCO_GL=osmesa before mujoco "
            "is imported. Observations (including point clouds) do not need rendering; only render() does."
        ) from err
