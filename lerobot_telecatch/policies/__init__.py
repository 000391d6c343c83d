"""Policies of lerobot-telecatch: ``dp_u3r`` (DP-U3R, the paper's policy) and ``dp3`` (DP3 baseline),
both LeRobot diffusion policies with a point-cloud encoder; plus the fast dataset reader, the
``telecatch eval-mse`` evaluation and the latency helpers.

Importing this package registers the point-cloud processor step and installs the fast reader for
wide-column datasets (see ``fast_dataset``); LeRobot's plugin discovery imports it in every CLI.
"""
from __future__ import annotations

from . import fast_dataset, processor_pointcloud  # noqa: F401  (registers the processor step)

fast_dataset.install()
