"""Registers every LeRobot type this project provides (imported by LeRobot's plugin discovery through
``lerobot_env_telecatch``, which loads the modules of its ``lerobot_env_telecatch.extensions`` entry-point
group, declared in this project's ``pyproject.toml``; or explicitly). Each import below registers its
types as a side effect; a stage that is not installed/complete is skipped so the others still register."""
from __future__ import annotations

import importlib
import logging

from .core.video_backend import quiet_torchcodec_fallback

_log = logging.getLogger(__name__)

PLUGIN_MODULES = (
    "lerobot_telecatch.policies.dp_u3r.configuration_dp_u3r",
    "lerobot_telecatch.policies.dp3.configuration_dp3",
    "lerobot_telecatch.daim.teleoperators",
    "lerobot_telecatch.daim.operator_env",  # registers the gym id of --env.type=telecatch --env.operator=...
    "lerobot_telecatch.daim.denoise_hook",  # registers the DAIM denoising hook the policies attach
    "lerobot_telecatch.robot.config_telecatch_sim",  # registers the Robot type telecatch_sim (lerobot-record etc.)
)


def register_all() -> list[str]:
    """Import every plugin module; returns the ones that registered."""
    loaded = []
    for name in PLUGIN_MODULES:
        try:
            importlib.import_module(name)
            loaded.append(name)
        except ModuleNotFoundError as err:
            if err.name and name.startswith(err.name):
                continue  # that stage is not part of this install
            _log.exception("plugin %s failed to import", name)
        except Exception:  # noqa: BLE001
            _log.exception("plugin %s failed to import", name)
    return loaded


quiet_torchcodec_fallback()  # every lerobot-* CLI imports this module: see core/video_backend.py
LOADED = register_all()
