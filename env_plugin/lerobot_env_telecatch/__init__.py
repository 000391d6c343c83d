"""lerobot_env_telecatch: the Tele-Catch dexterous catching benchmark (stage 1 of lerobot-telecatch).

Importing this package registers the gymnasium ids ``lerobot_env_telecatch/Catch-v0`` (any hand,
object and launch via kwargs) and one shortcut id per hand, and, when LeRobot is installed, the
LeRobot env type ``telecatch``. LeRobot imports it by itself (plugin discovery: the distribution
name starts with ``lerobot_env_``).

Extensions: this package imports nothing of the packages built on it. Instead it imports every module
declared in the entry-point group ``lerobot_env_telecatch.extensions`` (``importlib.metadata``), so a
package that only LeRobot's prefix-based discovery would miss is still imported wherever this env is:
``lerobot-telecatch`` declares ``lerobot_telecatch.plugins`` there (the ``dp_u3r`` / ``dp3`` policies,
the glove teleoperators, the operator env). A failing extension is logged, not raised, as LeRobot
does for its plugins.
"""
from __future__ import annotations

import importlib.metadata
import importlib.util
import logging
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering by default; set MUJOCO_GL to override

import gymnasium as gym  # noqa: E402

__version__ = "0.1.0"
ENV_ID = "lerobot_env_telecatch/Catch-v0"
ENTRY_POINT = "lerobot_env_telecatch.catch_env:TelecatchEnv"
DEFAULT_EPISODE_STEPS = 50
EXTENSIONS_GROUP = "lerobot_env_telecatch.extensions"

HAND_IDS = {"shadow": "lerobot_env_telecatch/CatchShadow-v0", "linker16": "lerobot_env_telecatch/CatchLinker16-v0",
            "linker20": "lerobot_env_telecatch/CatchLinker20-v0"}


def _register_gym() -> None:
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point=ENTRY_POINT, max_episode_steps=None, disable_env_checker=True)
    for hand, env_id in HAND_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs={"hand": hand}, disable_env_checker=True)


def _register_lerobot() -> None:
    if importlib.util.find_spec("lerobot") is None:
        return
    from . import configuration_telecatch  # noqa: F401  (registers EnvConfig "telecatch")


def load_extensions(group: str = EXTENSIONS_GROUP) -> list[str]:
    """Import the module of every entry point in ``group``; returns the ones that loaded."""
    loaded = []
    for entry in importlib.metadata.entry_points(group=group):
        try:
            entry.load()
            loaded.append(entry.value)
        except Exception:  # noqa: BLE001 - LeRobot logs plugin import errors the same way
            logging.getLogger(__name__).exception("extension %s = %s (entry point group %s) failed to import",
                                                  entry.name, entry.value, group)
    return loaded


_register_gym()
_register_lerobot()
EXTENSIONS = load_extensions()
