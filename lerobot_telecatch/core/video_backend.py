"""The video backend, decided: ``pyav`` (the ``av`` package, a LeRobot dependency).

Tele-Catch datasets store no videos (``use_videos=False``: states, actions and point clouds only), so
no decoder is ever used by this project. LeRobot still picks a default decoder whenever a
``LeRobotDataset`` or a ``DatasetConfig`` (every ``lerobot-train`` run, even ``--help``) is built:
``lerobot.utils.import_utils.get_safe_default_video_backend`` tries ``import torchcodec``, and where
torchcodec is installed but cannot load (measured on this project's machine: no FFmpeg shared
libraries, ``libavutil.so.56..60: cannot open shared object file``) it logs a ~120-line WARNING
holding torchcodec's five load tracebacks, then falls back to ``pyav``. The run is fine; the
traceback reads as a failure.

``quiet_torchcodec_fallback()`` adds a ``logging.Filter`` to that one LeRobot logger which turns that
one record into one INFO line naming the cause and the backend used. Nothing else changes: LeRobot
still decides (torchcodec where it loads, pyav where it does not), so a user who enables videos keeps
LeRobot's own decoding. It is installed by the ``telecatch`` CLI and by ``lerobot_telecatch.plugins``
(imported by every ``lerobot-*`` CLI through the env package's extensions).
"""
from __future__ import annotations

import logging

VIDEO_BACKEND = "pyav"          # what LeRobot falls back to; pass it as ``video_backend=`` to skip the probe
LEROBOT_LOGGER = "lerobot.utils.import_utils"
FALLBACK_MARK = "'torchcodec' is installed but cannot be loaded"


def _cause(message: str) -> str:
    """The first missing-library line of torchcodec's load error (``libavutil.so.60: cannot open ...``)."""
    for line in message.splitlines():
        if line.startswith("OSError:") and "cannot open shared object" in line:
            return line.removeprefix("OSError:").strip()
    return message.splitlines()[0].strip() if message.strip() else "unknown cause"


class TorchcodecFallbackFilter(logging.Filter):
    """Rewrites LeRobot's "torchcodec is installed but cannot be loaded" WARNING into one INFO line."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if FALLBACK_MARK in message:
            record.msg = (f"torchcodec cannot be loaded ({_cause(message)}; it needs FFmpeg 4-8 shared "
                          f"libraries); LeRobot decodes videos with {VIDEO_BACKEND!r}. Tele-Catch datasets "
                          "store no videos.")
            record.args = ()
            record.levelno, record.levelname = logging.INFO, "INFO"
            return logging.getLogger(record.name).isEnabledFor(logging.INFO)
        return True


def quiet_torchcodec_fallback() -> None:
    """Install ``TorchcodecFallbackFilter`` on LeRobot's import_utils logger (idempotent)."""
    logger = logging.getLogger(LEROBOT_LOGGER)
    if not any(isinstance(f, TorchcodecFallbackFilter) for f in logger.filters):
        logger.addFilter(TorchcodecFallbackFilter())


__all__ = ["VIDEO_BACKEND", "TorchcodecFallbackFilter", "quiet_torchcodec_fallback"]
