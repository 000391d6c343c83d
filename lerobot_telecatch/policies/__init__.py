"""Policies of lerobot-telecatch: ``dp_u3r`` (DP-U3R, the paper's policy) and ``dp3`` (DP3 baseline),
both LeRobot diffusion policies with a point-cloud encoder; plus the fast dataset reader, the
``telecatch eval-mse`` evaluation and the latency helpers.

Importing this package registers the point-cloud processor step and installs the fast reader, which
serves only datasets of the Tele-Catch schema on LeRobot 0.6.1 (see ``fast_dataset``; off with
``LEROBOT_TELECATCH_FAST_READER=0``); LeRobot's plugin discovery imports it in every CLI.
"""
from __future__ import annotations

from . import fast_dataset, processor_pointcloud  # noqa: F401  (registers the processor step)

fast_dataset.install()
