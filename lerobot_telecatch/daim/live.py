"""``telecatch teleop``: the live loop at 60 Hz real time - sim + teleoperator + policy + DAIM.

Each tick: read the teleoperator (the env wrapper polls the UDP glove / replay / synthetic operator),
run the policy with DAIM in its denoising loop (or, without a policy, execute the reference), step the
sim, sleep to the next deadline. Per frame it logs x_ref, the executed action, alpha and the glove
validity (``frames.jsonl``), counts missed deadlines, and can record the episodes as a LeRobotDataset of
shared-autonomy demonstrations (the reference is stored as ``teleop.action``, never ``observation.*``).

``async_inference`` (the default with a policy): the policy runs in a second process (``PolicyWorker``)
on the tick's observation while this process steps the sim, and its plan drives the next tick at the
chunk's time index for that tick (``LookaheadPlan``; ``eval-teleop --policy_delay_ticks=1`` evaluates the
same schedule). A tick then costs max(sim, policy) instead of their sum. A plan still in flight at a
tick is waited for at most ``plan_wait_ms``; then the tick runs the previous plan's action for it
(``late_plans.LatePlanSchedule``) rather than miss its deadline, and the summary counts such late-plan
ticks. ``async_inference=False`` plans and acts on the same observation in this process
(``n_action_steps`` actions per chunk).
"""
from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.daim_config import DAIMConfig, parse_mixer_spec
from ..core.episode import run_episode
from ..core.keys import TELEOP_ACTION, TELEOP_VALID
from ..policies.runtime import policy_step, start_episode
from .late_plans import LatePlanSchedule

_log = logging.getLogger(__name__)


@dataclass
class TeleopConfig:
    hand: str = "shadow"
    object: str = "ball"
    launch_mode: str = "throw"
    operator: str = "udp"            # udp[:PORT], replay:PATH, or a synthetic profile (novice/expert/ideal)
    operator_seed: int = 0
    policy_path: str | None = None   # a LeRobot diffusion-family checkpoint; None = teleoperation only
    mixer: str = "daim"              # a mixer spec, as eval-teleop's: "anchored:authority_rise_s=0.25,slip_margin_m=0.02"
    beta_v: float = 10.0             # (a spec naming beta_v / beta_w wins over these two)
    beta_w: float = 0.1
    n_action_steps: int | None = None  # synchronous mode only: actions per chunk (None = the checkpoint's)
    async_inference: bool = True     # the policy in a second process, one tick ahead (re-plans every tick)
    plan_ahead: int = 4              # async: actions per plan (while a plan is late its predecessor covers them)
    plan_wait_ms: float = 8.0        # async: most a tick waits for a late plan (<= half a tick), then older actions
    wait_for_plans: bool = False     # async: wait for every plan (the exact --policy_delay_ticks=1 schedule)
                                     # (always so with realtime=False; see daim/late_plans.py)
    torch_threads: int = 1           # the policy's intra-op threads (batch-1 chunks are slower with more)
    pin_cores: bool = False          # async, >= 2 cores: the policy on the last core, this loop on the others
                                     # (no measurable effect on this 2-core VM, BENCHMARKS.md)
    episodes: int = 1
    episode_length: int = 50
    seed: int = 0
    fps: float = 60.0
    realtime: bool = True            # sleep to each deadline (False: as fast as possible)
    viewer: bool = False             # mujoco.viewer passive window (needs a display)
    record_repo_id: str | None = None  # e.g. "local/telecatch_shared_autonomy": write a LeRobotDataset
    record_root: str | None = None
    record_point_cloud: bool = False   # also record the cloud (the training schema; rendering it costs the tick)
    out: str = "outputs/teleop"

    def __post_init__(self) -> None:
        if self.plan_ahead < 2:
            raise ValueError(f"plan_ahead={self.plan_ahead}: a pipelined plan needs its actions for two ticks at least")
        if not self.plan_wait_ms >= 0:
            raise ValueError(f"plan_wait_ms={self.plan_wait_ms}: expected a wait in milliseconds >= 0")
        if not self.fps > 0:
            raise ValueError(f"fps={self.fps}: expected a control rate > 0 (Hz)")


class DeadlineClock:
    """Fixed-rate ticks on the monotonic clock; counts ticks whose work overran the period.

    ``restart()`` (the start of an episode) forgets the schedule: the reset and the first plan are the
    episode's set-up, not a control tick. ``deadlines`` counts the waits that had a deadline to meet."""

    def __init__(self, fps: float, realtime: bool = True, clock=time.monotonic, sleep=time.sleep):
        self.period, self.realtime, self.clock, self.sleep = 1.0 / fps, realtime, clock, sleep
        self.next = None
        self.ticks = 0
        self.deadlines = 0
        self.missed = 0
        self.work_s: list[float] = []  # per tick with a deadline: time from its start to the next wait()
        self._started = None

    def restart(self) -> None:
        self.next = self._started = None

    def wait(self) -> None:
        now = self.clock()
        self.ticks += 1
        if self._started is not None:
            self.work_s.append(now - self._started)
        if self.next is None:
            self.next = now + self.period
            self._started = now
            return
        self.deadlines += 1
        if now > self.next:
            self.missed += 1
            self.next = now + self.period  # do not try to catch up: the next tick starts now
        else:
            if self.realtime:
                self.sleep(self.next - now)
            self.next += self.period
        self._started = self.clock()

    @property
    def missed_fraction(self) -> float:
        return self.missed / max(self.deadlines, 1)

    def work_ms(self) -> dict:
        """Percentiles of the per-tick work (ms): what a tick needs, whatever the deadline did."""
        if not self.work_s:
            return {}
        work = np.asarray(self.work_s) * 1e3
        return {**{f"p{q}": round(float(np.percentile(work, q)), 2) for q in (50, 90, 99)},
                "max": round(float(work.max()), 2), "period": round(self.period * 1e3, 2)}


class _InProcessController:
    """Plan and act on the same observation, in this process (``async_inference=False``)."""

    def __init__(self, cfg: TeleopConfig):
        from ..policies.runtime import load_policy, set_torch_threads
        from .denoise_hook import attach_daim

        set_torch_threads(cfg.torch_threads)
        self.lp = load_policy(cfg.policy_path, n_action_steps=cfg.n_action_steps)
        self.handle = attach_daim(self.lp.policy, _daim_config(cfg), preprocessor=self.lp.preprocessor)
        self.needs_point_cloud = self.lp.needs_point_cloud

    def start_episode(self, seed: int, obs: dict) -> None:
        start_episode(self.lp, seed)

    def act(self, obs: dict) -> tuple[np.ndarray, float]:
        action = policy_step(self.lp, obs)
        alpha = self.handle.last_alpha
        return action, (float(alpha[0]) if alpha is not None else 0.0)

    def end_episode(self) -> None:
        pass

    late_plan_ticks = 0  # plans are never late in one process

    def plan_counts(self) -> dict:
        return {}

    def plan_index(self) -> int | None:
        return None

    def close(self) -> None:
        pass


class _PipelinedController:
    """The policy in a ``PolicyWorker`` process, one tick ahead (``LookaheadPlan``'s schedule when every
    plan is on time). A plan still in flight at a tick is waited for up to ``plan_wait_ms``; after that
    the tick runs the newest plan's action for it (``LatePlanSchedule``) instead of stalling, unless
    ``wait_for_plans``. Only a plan with no action left is waited for without limit."""

    def __init__(self, cfg: TeleopConfig):
        from .policy_worker import PolicyWorker

        if cfg.n_action_steps not in (None, 1):
            raise ValueError(f"n_action_steps={cfg.n_action_steps} needs async_inference=False: the "
                             "pipelined loop re-plans at every tick")
        self.loop_cores, worker_cores = split_cores() if cfg.pin_cores else (None, None)
        self.worker = PolicyWorker(cfg.policy_path, _daim_config(cfg), torch_threads=cfg.torch_threads,
                                   cores=worker_cores, n_ahead=cfg.plan_ahead)
        self.needs_point_cloud = self.worker.info.needs_point_cloud
        self.schedule = LatePlanSchedule(cfg.plan_ahead)
        self.wait_for_plans = cfg.wait_for_plans or not cfg.realtime
        self.plan_wait_s = min(max(cfg.plan_wait_ms, 0.0) / 1e3, 0.5 / cfg.fps)  # at most half a tick
        self.tick = 0
        self.submitted_at = 0
        self.plan_waits = 0  # real-time ticks that had to wait: the newest plan had no action left

    def start_episode(self, seed: int, obs: dict) -> None:
        """Before the clock starts: the plan on obs_0 gives tick 0's action and tick 1's."""
        self.worker.reset(seed)
        self.schedule.start(*self.worker.plan(obs))
        self.tick = 0

    def act(self, obs: dict) -> tuple[np.ndarray, float]:
        t, worker = self.tick, self.worker
        self.tick += 1
        if worker.in_flight:  # the plan submitted at tick ``submitted_at``, on that tick's observation
            arrived = self.wait_for_plans or worker.ready(self.plan_wait_s)
            if arrived or not self.schedule.has_action_for(t):
                self.plan_waits += not arrived
                self.schedule.receive(*worker.collect(), planned_at=self.submitted_at)
        action = self.schedule.action_for(t)
        if t > 0 and not worker.in_flight:  # (tick 0 runs the plan on obs_0, made before the clock)
            worker.submit(obs)  # planned while the sim executes this tick's action
            self.submitted_at = t
        return action

    def end_episode(self) -> None:
        self.worker.drain()

    @property
    def late_plan_ticks(self) -> int:
        """Ticks so far that ran a late plan's action (its index >= 2)."""
        return self.schedule.late_ticks

    def plan_counts(self) -> dict:
        """For the summary: late-plan ticks, ticks that had to wait for a plan, the worker's time per plan."""
        plan_ms = np.asarray(self.worker.plan_s) * 1e3
        return {"late_plan_ticks": self.late_plan_ticks, "plan_waits": self.plan_waits,
                "plan_ms": {f"p{q}": round(float(np.percentile(plan_ms, q)), 2) for q in (50, 90, 99)}
                if len(plan_ms) else {}}

    def plan_index(self) -> int | None:
        """The last executed action's index in its plan (1 = on time)."""
        return self.schedule.last_index

    def close(self) -> None:
        self.worker.close()


def split_cores() -> tuple[set[int] | None, set[int] | None]:
    """(cores of the control loop, core of the policy worker): the last allowed core for the policy, the
    rest for the loop; (None, None) with fewer than 2 cores or no affinity API (the OS decides)."""
    if not hasattr(os, "sched_getaffinity"):
        return None, None
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        return None, None
    return set(cores[:-1]), {cores[-1]}


def _counts(controller) -> dict:
    return controller.plan_counts() if controller is not None else {}


def _late_plan_ticks(controller) -> int:
    return controller.late_plan_ticks if controller is not None else 0


def _daim_config(cfg: TeleopConfig) -> DAIMConfig:
    """The mixer spec ``cfg.mixer`` with ``cfg.beta_v`` / ``cfg.beta_w`` for the fields the spec leaves unset."""
    return parse_mixer_spec(cfg.mixer, beta_v=cfg.beta_v, beta_w=cfg.beta_w)


class LiveTicks:
    """The live loop's hooks for the one episode loop (``core.episode.run_episode``): ``act`` paces the tick
    (``DeadlineClock.wait``) and asks the controller (or, without one, executes the reference); ``on_step``
    records the frame, logs it and syncs the viewer."""

    def __init__(self, controller, clock: DeadlineClock, log, recorder=None, viewer=None):
        self.controller, self.clock, self.log, self.recorder, self.viewer = controller, clock, log, recorder, viewer
        self.episode = self.seed = self.t = 0
        self.ref, self.valid, self.alpha, self.executed = None, 0.0, 0.0, None

    def start(self, episode: int, seed: int) -> None:
        self.episode, self.seed = episode, seed

    def on_reset(self, obs: dict) -> None:
        if self.controller is not None:
            self.controller.start_episode(self.seed, obs)
        self.clock.restart()

    def act(self, obs: dict, step: int) -> np.ndarray:
        self.clock.wait()
        self.t = step
        self.ref, self.valid = obs[TELEOP_ACTION].copy(), float(obs[TELEOP_VALID][0])
        if self.controller is None:
            action, self.alpha = self.ref, 1.0
        else:
            action, self.alpha = self.controller.act(obs)
        self.executed = self.ref if (self.controller is None and self.valid) else np.asarray(action, np.float32)
        return action

    def on_step(self, obs: dict, action, reward: float, terminated: bool, truncated: bool, info: dict) -> None:
        if self.recorder is not None:
            self.recorder.add(obs, self.executed, reward, info.get("is_success", False), terminated or truncated,
                              self.ref, self.valid, self.alpha)
        plan_index = self.controller.plan_index() if self.controller else None
        self.log.write(json.dumps({"episode": self.episode, "t": self.t, "x_ref": np.round(self.ref, 4).tolist(),
                                   "action": np.round(self.executed, 4).tolist(), "alpha": self.alpha,
                                   "teleop_valid": self.valid, "plan_index": plan_index}) + "\n")
        if self.viewer is not None:
            self.viewer.sync()


def _episode(ticks: LiveTicks, env, episode: int, seed: int) -> dict:
    """One live episode through the shared loop; its summary row."""
    clock, controller = ticks.clock, ticks.controller
    missed_before, late_before = clock.missed, _late_plan_ticks(controller)
    ticks.start(episode, seed)
    ep = run_episode(env, seed, ticks.act, on_reset=ticks.on_reset, on_step=ticks.on_step)
    if controller is not None:
        controller.end_episode()
    if ticks.recorder is not None:
        ticks.recorder.save_episode()
    return {"seed": seed, "success": bool(ep.info.get("is_success")), "steps": ep.steps,
            "missed_deadlines": clock.missed - missed_before,
            "late_plan_ticks": _late_plan_ticks(controller) - late_before}


def _make_env(cfg: TeleopConfig, controller):
    from .operator_env import make_teleop_env

    cloud = bool(controller and controller.needs_point_cloud) or bool(cfg.record_repo_id and cfg.record_point_cloud)
    return make_teleop_env(operator=cfg.operator, operator_seed=cfg.operator_seed, operator_drives=controller is None,
                           hand=cfg.hand, object=cfg.object, launch_mode=cfg.launch_mode,
                           episode_steps=cfg.episode_length, point_cloud=cloud, render_mode=None)


def _recorder(cfg: TeleopConfig, env):
    if not cfg.record_repo_id:
        return None
    from .sa_recorder import SharedAutonomyRecorder

    return SharedAutonomyRecorder(env, cfg.record_repo_id, cfg.record_root, cfg.fps, f"telecatch_{cfg.hand}")


def _viewer(cfg: TeleopConfig, env):
    if not cfg.viewer:
        return None
    import mujoco.viewer

    return mujoco.viewer.launch_passive(env.unwrapped.model, env.unwrapped.data)


def _summary(cfg: TeleopConfig, controller, clock: DeadlineClock, episodes: list[dict]) -> dict:
    summary = {"episodes": episodes, "fps": cfg.fps, "async_inference": bool(controller and cfg.async_inference),
               "ticks": clock.ticks, "deadlines": clock.deadlines, "missed_deadlines": clock.missed,
               "missed_fraction": clock.missed_fraction, "tick_work_ms": clock.work_ms(), **_counts(controller)}
    if "late_plan_ticks" in summary:
        summary["late_plan_fraction"] = summary["late_plan_ticks"] / max(clock.ticks, 1)
    return summary


def run(cfg: TeleopConfig) -> int:
    logging.basicConfig(level=logging.INFO)
    from .policy_worker import real_time_section

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    controller = None
    if cfg.policy_path:
        controller = (_PipelinedController if cfg.async_inference else _InProcessController)(cfg)
    env = _make_env(cfg, controller)
    clock = DeadlineClock(cfg.fps, cfg.realtime)
    ticks = LiveTicks(controller, clock, (out / "frames.jsonl").open("w"), _recorder(cfg, env), _viewer(cfg, env))
    episodes = []
    try:
        with real_time_section(getattr(controller, "loop_cores", None)):
            for ep in range(cfg.episodes):
                episodes.append(_episode(ticks, env, ep, cfg.seed + ep))
    finally:
        _close(ticks, env, controller)
    summary = _summary(cfg, controller, clock, episodes)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary))
    return 0


def _close(ticks: LiveTicks, env, controller) -> None:
    ticks.log.close()
    if ticks.recorder is not None:
        ticks.recorder.finalize()
    if ticks.viewer is not None:
        ticks.viewer.close()
    env.close()
    if controller is not None:
        controller.close()
