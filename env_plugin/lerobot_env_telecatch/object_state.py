"""What the policy is told about the object: ``privileged`` | ``tracked`` | ``none`` (``CatchConfig.object_state``).

- ``privileged`` (default): the simulator's object pose and velocities, palm and fingertip positions
  (31 values, ``ENV_STATE_NAMES``), as every earlier dataset and checkpoint.
- ``tracked``: what a real 2D/3D tracker gives (the paper's real system tracks the object with CSRT): the
  object's position with noise, latency and dropouts, and its velocity by finite differences of those
  positions; no orientation, no angular velocity. Then the palm and fingertip positions (forward kinematics
  of the robot's own joints: proprioception). 24 values: ``TRACKED_OBJECT_NAMES`` then the palm and tips.
- ``none``: proprioception and the point cloud only: the palm and fingertip positions (18 values).

The env's ``environment_state()`` method stays the simulator's privileged state in every setting (the expert,
the collector's quality check and the synthetic operators read it: the expert acts on privileged state, a
human operator sees the real object); only the ``environment_state`` *observation* changes.

The tracker draws from its own random stream (spawned from the episode seed like the point cloud's), so a
seed gives the same launches, randomisation and expert actions in every setting.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .hands import FINGER_NAMES

OBJECT_STATE_MODES = ("privileged", "tracked", "none")
ENV_STATE_NAMES = (  # the privileged state, 31 (re-exported by catch_env)
    [f"object_pos_{a}" for a in "xyz"] + [f"object_quat_{a}" for a in "wxyz"]
    + [f"object_lin_vel_{a}" for a in "xyz"] + [f"object_ang_vel_{a}" for a in "xyz"]
    + [f"palm_pos_{a}" for a in "xyz"]
    + [f"{f}_tip_pos_{a}" for f in FINGER_NAMES for a in "xyz"]
)
PROPRIO_SLICE = slice(13, 31)  # palm and fingertip positions in the privileged 31-vector
TRACKED_POS, TRACKED_VEL = slice(0, 3), slice(3, 6)  # the object's estimate in the tracked state
TRACKED_OBJECT_NAMES = tuple([f"tracked_object_pos_{a}" for a in "xyz"]
                             + [f"tracked_object_lin_vel_{a}" for a in "xyz"])


@dataclass
class TrackerConfig:
    """The ``tracked`` setting's object tracker (fixed before any policy was trained on it; issue 14).

    latency_steps: control steps between a frame and its estimate (2 = 33 ms at 60 Hz: a camera frame plus
        tracking and depth lookup). position_noise: std of the position error per axis (m). dropout: per-step
        probability that a frame gives no estimate (the last one is held). velocity_smoothing: exponential
        smoothing of the finite-difference velocity (0 = raw differences).
    """

    latency_steps: int = 2
    position_noise: float = 0.004
    dropout: float = 0.1
    velocity_smoothing: float = 0.5

    def __post_init__(self) -> None:
        if self.latency_steps < 0:
            raise ValueError(f"tracker.latency_steps={self.latency_steps}; expected an integer >= 0")
        if self.position_noise < 0:
            raise ValueError(f"tracker.position_noise={self.position_noise}; expected metres >= 0")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"tracker.dropout={self.dropout}; expected a probability in [0, 1)")
        if not 0.0 <= self.velocity_smoothing < 1.0:
            raise ValueError(f"tracker.velocity_smoothing={self.velocity_smoothing}; expected a value in [0, 1)")


def check_object_state(mode: str, field: str = "object_state") -> str:
    if mode not in OBJECT_STATE_MODES:
        raise ValueError(f"{field}={mode!r}; expected one of {OBJECT_STATE_MODES}")
    return mode


def env_state_names(mode: str) -> tuple[str, ...]:
    """The ``environment_state`` observation's names in a setting."""
    check_object_state(mode)
    proprio = tuple(ENV_STATE_NAMES[PROPRIO_SLICE])
    if mode == "privileged":
        return tuple(ENV_STATE_NAMES)
    return TRACKED_OBJECT_NAMES + proprio if mode == "tracked" else proprio


def observed_state(mode: str, privileged: np.ndarray, tracked_pos: np.ndarray | None,
                   tracked_vel: np.ndarray | None) -> np.ndarray:
    """The ``environment_state`` observation from the privileged (31,) state and the tracker's estimate."""
    if mode == "privileged":
        return privileged
    proprio = privileged[PROPRIO_SLICE]
    if mode == "none":
        return proprio.copy()
    return np.concatenate((tracked_pos, tracked_vel, proprio))


class ObjectTracker:
    """Position estimates with latency, Gaussian noise and dropouts; velocity by finite differences.

    ``reset(rng, pos)`` at the episode's start (the object's start position is seen, velocity 0), then
    ``update(pos)`` once per control step with the simulator's position at that step; ``position`` /
    ``velocity`` are the current estimate (3,). Each update draws the same numbers from ``rng`` whether or not
    the frame drops out, so the stream never depends on the outcome."""

    def __init__(self, cfg: TrackerConfig, dt: float):
        self.cfg, self.dt = cfg, float(dt)
        self.rng: np.random.Generator | None = None
        self.position = np.zeros(3)
        self.velocity = np.zeros(3)
        self._queue: deque[np.ndarray] = deque()
        self._last_measured = np.zeros(3)
        self._steps_since = 0  # control steps since the last measurement

    def reset(self, rng: np.random.Generator, true_pos: np.ndarray) -> None:
        self.rng = rng
        start = np.array(true_pos, dtype=np.float64)
        self._queue = deque([start.copy() for _ in range(self.cfg.latency_steps)])
        self.position = self._measure(start)
        self.velocity = np.zeros(3)
        self._last_measured = self.position.copy()
        self._steps_since = 0

    def _measure(self, true_pos: np.ndarray) -> np.ndarray:
        return true_pos + self.cfg.position_noise * self.rng.standard_normal(3)

    def update(self, true_pos: np.ndarray) -> None:
        self._queue.append(np.array(true_pos, dtype=np.float64))
        seen = self._queue.popleft()                 # the frame of latency_steps ago
        lost = self.rng.random() < self.cfg.dropout
        measured = self._measure(seen)                # drawn either way
        self._steps_since += 1
        if lost:
            return
        raw = (measured - self._last_measured) / (self.dt * self._steps_since)
        s = self.cfg.velocity_smoothing
        self.velocity = s * self.velocity + (1.0 - s) * raw
        self.position = measured
        self._last_measured = measured
        self._steps_since = 0
