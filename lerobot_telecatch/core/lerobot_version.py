"""The one LeRobot version our patches of LeRobot internals were measured and tested equal on.

Each patch (the fast dataset reader, the collector's lean writer) asks ``patch_allowed(name)`` first: on
any other LeRobot version the patch is not applied, LeRobot's own code runs, and one warning per patch
and process says so.
"""
from __future__ import annotations

import warnings

TESTED_LEROBOT_VERSION = "0.6.1"

_warned: set[str] = set()


def installed_lerobot_version() -> str:
    import lerobot

    return str(getattr(lerobot, "__version__", "unknown"))


def patch_allowed(name: str, version: str | None = None) -> bool:
    """True on the tested LeRobot version; otherwise False, with one ``RuntimeWarning`` for ``name``."""
    version = installed_lerobot_version() if version is None else version
    if version == TESTED_LEROBOT_VERSION:
        return True
    if name not in _warned:
        _warned.add(name)
        warnings.warn(f"lerobot-telecatch: {name} is tested on LeRobot {TESTED_LEROBOT_VERSION} only; "
                      f"LeRobot {version} is installed, so LeRobot's own code runs instead (same results, "
                      "slower)", RuntimeWarning, stacklevel=2)
    return False
