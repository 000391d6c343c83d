"""The real-time loop's schedule when a plan arrives late (daim/late_plans.py), driven tick by tick."""
from __future__ import annotations

import numpy as np
import pytest

from lerobot_telecatch.daim.late_plans import LatePlanSchedule


def _plan(s: int, n: int = 4) -> np.ndarray:
    """A plan made on obs_s: its action for tick s + i is 100 s + i (so an executed value names both)."""
    return np.array([[100.0 * s + i] for i in range(n)])


def _run(arrivals: dict[int, int], n_ticks: int, n: int = 4):
    """Drive the schedule as the live loop does: ``arrivals[t] = s`` means the plan on obs_s arrives just
    before tick t executes. Returns the executed values and the schedule."""
    sched = LatePlanSchedule(n)
    sched.start(_plan(0, n), alpha=0.5)
    executed = []
    for t in range(n_ticks):
        if t in arrivals:
            sched.receive(_plan(arrivals[t], n), 0.5, planned_at=arrivals[t])
        executed.append(float(sched.action_for(t)[0][0]))
    return executed, sched


def test_on_time_plans_give_the_lookahead_schedule():
    # the plan on obs_{t-1} arrives before tick t: tick t runs its index 1 (LookaheadPlan)
    executed, sched = _run({t: t - 1 for t in range(2, 6)}, 6)
    assert executed == [0.0, 1.0, 101.0, 201.0, 301.0, 401.0]
    assert sched.late_ticks == 0 and sched.last_index == 1


def test_a_late_plan_runs_its_predecessor_at_later_indices():
    # the plan on obs_2 takes two ticks: ticks 3 and 4 run the plan on obs_1 at indices 2 and 3, then
    # the plan on obs_2 arrives (index 3 for tick 5), and the next, on obs_5, is on time again
    executed, sched = _run({2: 1, 5: 2, 6: 5}, 7)
    assert executed == [0.0, 1.0, 101.0, 102.0, 103.0, 203.0, 501.0]
    assert sched.late_ticks == 3


def test_no_action_left_is_an_error_the_loop_must_wait_for():
    sched = LatePlanSchedule(3)
    sched.start(_plan(0, 3), 0.0)
    assert sched.has_action_for(2) and not sched.has_action_for(3)
    with pytest.raises(ValueError, match="tick 3.*ticks 0..2"):
        sched.action_for(3)
    with pytest.raises(ValueError, match="4 actions"):
        sched.receive(_plan(1, 4), 0.0, planned_at=1)
    with pytest.raises(ValueError, match="n_ahead=1"):
        LatePlanSchedule(1)


def test_teleop_config_rejects_bad_timing_fields():
    from lerobot_telecatch.daim.live import TeleopConfig

    with pytest.raises(ValueError, match="plan_ahead=1"):
        TeleopConfig(plan_ahead=1)
    with pytest.raises(ValueError, match="plan_wait_ms=-1"):
        TeleopConfig(plan_wait_ms=-1.0)
    with pytest.raises(ValueError, match="fps=0"):
        TeleopConfig(fps=0.0)
