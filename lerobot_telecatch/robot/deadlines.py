"""Missed control deadlines of a robot paced by someone else's loop (LeRobot's record / rollout loops sleep
to each 1/fps deadline; the robot only sees when its ticks arrive)."""
from __future__ import annotations

import time

import numpy as np

RATE_CHECK_TICKS = 30


class TickMonitor:
    """Counts ticks that arrive late: more than ``(1 + tolerance)`` periods after the previous tick of the
    same catch. ``restart()`` at a catch start (the reset, and LeRobot's between-episode work, are no
    control ticks)."""

    def __init__(self, fps: float, tolerance: float = 0.1, clock=time.perf_counter):
        self.period, self.limit, self.clock = 1.0 / fps, (1.0 + tolerance) / fps, clock
        self.deadlines = 0  # ticks that had a deadline (every tick of a catch but its first)
        self.missed = 0
        self.worst_s = 0.0
        self._last: float | None = None
        self.first_gaps: list[float] = []  # the session's first gaps: is the loop running at our rate?

    def loop_rate_hz(self) -> float | None:
        """The loop's tick rate (1 / median gap of the first ``RATE_CHECK_TICKS`` deadlines), once known."""
        if len(self.first_gaps) < RATE_CHECK_TICKS:
            return None
        return 1.0 / float(np.median(self.first_gaps))

    def restart(self) -> None:
        self._last = None

    def tick(self) -> bool:
        """Record a tick now; True when it missed its deadline."""
        now = self.clock()
        last, self._last = self._last, now
        if last is None:
            return False
        gap = now - last
        self.deadlines += 1
        if len(self.first_gaps) < RATE_CHECK_TICKS:
            self.first_gaps.append(gap)
        self.worst_s = max(self.worst_s, gap)
        if gap > self.limit:
            self.missed += 1
            return True
        return False

    def snapshot(self) -> tuple[int, int]:
        return self.deadlines, self.missed
