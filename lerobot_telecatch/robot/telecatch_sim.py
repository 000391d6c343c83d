"""``TelecatchSim``: the catching env behind LeRobot's ``Robot`` contract.

Each tick of a LeRobot loop calls ``get_observation()`` then ``send_action(action)``; ``send_action``
applies the action and advances the sim one 60 Hz control step (the loop sleeps to each deadline, so the
sim runs in real time; late ticks are counted, ``deadlines.TickMonitor``).

Catches (one LeRobot episode = one catch): catch k launches ``objects[k % len(objects)]`` with env seed
``seed + k`` and lasts ``episode_steps`` ticks or until the object drops. When a dataset is recorded
(lerobot-record, lerobot-rollout with a recording strategy), LeRobot's episode boundaries drive the
catches (``lerobot_hooks``): the sim launches catch k at the first tick of episode k, ends the episode when
the catch ends (as the keyboard's "next" key would), holds still during LeRobot's reset phase (ends it
after ``pause_s``) and the catch's outcome is written when LeRobot saves the episode. Held ticks are not
stepped and their frames are not stored. Without a dataset (lerobot-teleoperate, lerobot-replay, rollout's
``base`` strategy), or with rollout's time-rotated ``dagger`` / ``sentry`` episodes, the next catch
launches ``pause_s`` after one ends.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from lerobot.robots.robot import Robot

from ..core import keys as K
from . import lerobot_hooks
from .catch_log import CatchRecord, log_catch
from .config_telecatch_sim import TelecatchSimConfig
from .deadlines import TickMonitor
from .features import ENV_KEYS, action_features, hand_names, observation_features

_log = logging.getLogger(__name__)
VALID_KEY = K.TELEOP_VALID  # our teleoperators' validity flag (0 = a silent glove)


@dataclass
class Tick:
    """One stepped control tick: the env observation the action was taken in, the executed action and
    what the step returned (what a dataset frame stores)."""

    obs: dict
    action: np.ndarray  # (A,) float32, executed
    reward: float
    success: bool
    done: bool
    catch: int


class TelecatchSim(Robot):
    config_class = TelecatchSimConfig
    name = "telecatch_sim"

    def __init__(self, config: TelecatchSimConfig):
        super().__init__(config)
        self.config = config
        self.state_names, self.action_names, _ = hand_names(config.hand)
        self._action_keys = list(action_features(config.hand))
        self.env = None
        self.env_object: str | None = None
        self.obs: dict | None = None        # the env observation of the current tick
        self.catch_index = 0
        self.record: CatchRecord | None = None  # the current catch
        self.catches: list[CatchRecord] = []    # every finished or cut catch, in order
        self.catch_active = False
        self.recording = False              # a LeRobot dataset is recorded from this robot
        self.episode_catches: list[CatchRecord] = []  # catches with frames in the episode being recorded
        self._pending: int | None = None    # launch this catch index at the next observation
        self.last_tick: Tick | None = None
        self._tick_taken = True             # the last tick was consumed by a dataset frame (or held)
        self._last_valid = np.zeros(len(self.action_names), dtype=np.float32)
        self.monitor = TickMonitor(config.fps, config.deadline_tolerance)
        self._pause_ticks, self._paused = round(config.pause_s * config.fps), 0
        self._rate_checked = False
        self.cameras: dict = {}  # LeRobot's loops size their image writers by this (the cloud is no camera)
        lerobot_hooks.install()
        lerobot_hooks.set_active(self)

    # ---- the contract's features -------------------------------------------------------------------
    @cached_property
    def observation_features(self) -> dict:
        cfg = self.config
        return observation_features(cfg.hand, cfg.point_cloud, cfg.operator is not None)

    @cached_property
    def action_features(self) -> dict:
        return action_features(self.config.hand)

    @property
    def is_connected(self) -> bool:
        return self.env is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:  # a simulated hand has nothing to calibrate
        pass

    def configure(self) -> None:
        pass

    # ---- connection --------------------------------------------------------------------------------
    def connect(self, calibrate: bool = True) -> None:
        if self.is_connected:
            raise RuntimeError("telecatch_sim is already connected")
        lerobot_hooks.set_active(self)
        self._launch(self.catch_index)

    def disconnect(self) -> None:
        if self.record is not None and self.catch_active:
            self._end_catch(finished=False)
        if self.env is not None:
            self.env.close()
        self.env = None
        lerobot_hooks.clear_active(self)

    # ---- catches -----------------------------------------------------------------------------------
    def object_for(self, catch: int) -> str:
        return self.config.objects[catch % len(self.config.objects)]

    def seed_for(self, catch: int) -> int:
        return self.config.seed + catch

    def _make_env(self, obj: str):
        cfg = self.config
        kwargs = dict(hand=cfg.hand, object=obj, launch_mode=cfg.launch_mode, episode_steps=cfg.episode_steps,
                      point_cloud=cfg.point_cloud, randomize=cfg.randomize, render_mode=None)
        if cfg.operator is None:
            from lerobot_env_telecatch.catch_env import TelecatchEnv

            return TelecatchEnv(**kwargs)
        from lerobot_telecatch.daim.operator_env import make_teleop_env

        return make_teleop_env(operator=cfg.operator, operator_seed=cfg.operator_seed, operator_drives=False,
                               operator_dynamics=cfg.operator_dynamics, **kwargs)

    def _launch(self, catch: int) -> None:
        """Reset the sim for catch ``catch`` (building the object's scene when it changes)."""
        obj = self.object_for(catch)
        if self.env is None or self.env_object != obj:
            if self.env is not None:
                self.env.close()  # one env at a time: a UDP operator binds its port once
            self.env, self.env_object = self._make_env(obj), obj
        seed = self.seed_for(catch)
        self.obs, _ = self.env.reset(seed=seed)
        cfg = self.config
        self.catch_index, self.catch_active, self._pending = catch, True, None
        self.record = CatchRecord(catch=catch, seed=seed, object=obj, hand=cfg.hand, launch_mode=cfg.launch_mode)
        self.record.object_path.append(self._object_pos())
        self.monitor.restart()
        self._deadlines0 = self.monitor.snapshot()

    def _end_catch(self, finished: bool, info: dict | None = None) -> None:
        rec = self.record
        deadlines, missed = self.monitor.snapshot()
        rec.deadlines, rec.missed_deadlines = deadlines - self._deadlines0[0], missed - self._deadlines0[1]
        rec.finished = finished
        if info is not None:
            rec.success, rec.dropped = bool(info.get("is_success", False)), bool(info.get("dropped", False))
        self.catch_active = False
        self.catches.append(rec)
        self._paused = 0
        log_catch(rec, self.config.log_dir)
        if finished and self.waits_for_episodes:
            lerobot_hooks.request_episode_end()  # one LeRobot episode = one catch

    def start_next_catch(self) -> None:
        """LeRobot saved an episode: the next tick launches the next catch."""
        if self.catch_active:
            self._end_catch(finished=False)
        self._pending = self.catch_index + 1

    def restart_catch(self) -> None:
        """LeRobot discarded an episode (re-record): the next tick launches the same catch again."""
        if self.catch_active:
            self.catch_active = False  # a discarded catch is not logged
        self._pending = self.catch_index

    def attach_dataset(self, first_catch: int) -> None:
        """A dataset is recorded from this robot: its episodes drive the catches, starting at ``first_catch``
        (a resumed dataset's episode count, so seeds never repeat)."""
        self.recording = True
        if self.is_connected:  # rollout connects first: the first recorded tick launches a fresh catch
            self._pending = first_catch
        else:                  # record connects after creating the dataset: connect() launches it
            self.catch_index = first_catch

    @property
    def task(self) -> str | None:
        """The current object's task sentence (what the collector stores as the episode's task)."""
        return self.env.unwrapped.task_description if self.env is not None else None

    def _object_pos(self) -> list[float]:
        return [round(float(v), 6) for v in self.obs[ENV_KEYS["environment_state"]][:3]]

    # ---- the control tick --------------------------------------------------------------------------
    def _require_connected(self) -> None:
        if not self.is_connected:
            raise RuntimeError("telecatch_sim is not connected: call connect() first")

    def get_observation(self) -> dict:
        self._require_connected()
        if self._pending is not None:
            self._launch(self._pending)
        elif not self.catch_active and not self.waits_for_episodes and self._paused >= self._pause_ticks:
            self._launch(self.catch_index + 1)
        lerobot_hooks.publish_observation(self.obs, self.catch_index, self.record.seed)
        return {key: np.asarray(self.obs[ENV_KEYS[key]]) for key in self.observation_features}

    def action_vector(self, action: dict) -> np.ndarray:
        """``{"<actuator>.pos": value}`` -> (A,) float32 (the precision a dataset stores, so a replayed
        episode executes exactly what was recorded); a clear error naming missing keys."""
        missing = [k for k in self._action_keys if k not in action]
        if missing:
            raise KeyError(f"telecatch_sim.send_action: missing {missing[:4]}{'...' if len(missing) > 4 else ''} "
                           f"({len(missing)} of {len(self._action_keys)} actuator keys '<actuator>.pos')")
        return np.array([float(action[k]) for k in self._action_keys], dtype=np.float32)

    def send_action(self, action: dict) -> dict:
        self._require_connected()
        a = self.action_vector(action)
        held = VALID_KEY in action and float(action[VALID_KEY]) < 0.5
        if held:
            a = self._last_valid.copy()  # a silent teleoperator: hold the last valid command
        else:
            self._last_valid = a
        if not self.catch_active:  # the catch is over: the sim holds still until the next one
            self.last_tick, self._tick_taken = None, True
            self._paused += 1
            if self.waits_for_episodes and self._paused == max(self._pause_ticks, 1):
                lerobot_hooks.request_episode_end()  # the pause is over: end LeRobot's reset phase
            return dict(zip(self._action_keys, a.tolist()))
        self.monitor.tick()
        if not self._rate_checked:
            self._check_loop_rate()
        obs_before = self.obs
        self.obs, reward, terminated, truncated, info = self.env.step(a)
        rec = self.record
        rec.steps += 1
        rec.held_ticks += held
        rec.object_path.append(self._object_pos())
        done = bool(terminated or truncated)
        self.last_tick = Tick(obs_before, a, float(reward), bool(info.get("is_success", False)), done,
                              self.catch_index)
        self._tick_taken = False
        if done:
            self._end_catch(finished=True, info=info)
        return dict(zip(self._action_keys, a.tolist()))

    def _check_loop_rate(self) -> None:
        """Warn once when LeRobot's loop ticks far slower than the sim's rate (e.g. lerobot-rollout's default
        --fps=30): the sim advances 1/60 s per tick, so the catch would run in slow motion."""
        rate = self.monitor.loop_rate_hz()
        if rate is None:
            return
        self._rate_checked = True
        if rate < self.config.fps / 1.5:
            _log.warning("telecatch_sim: ticks arrive at %.1f Hz (median of the first %d) but the sim steps "
                         "1/%d s per tick: run the loop at --fps=%d (--dataset.fps=%d); a slower rate is a "
                         "slow-motion catch (or an overloaded machine)", rate, len(self.monitor.first_gaps),
                         self.config.fps, self.config.fps, self.config.fps)

    def take_tick(self) -> Tick | None:
        """The last stepped tick, once (a dataset frame is stored for it); None for a held tick."""
        if self._tick_taken:
            return None
        self._tick_taken = True
        self.record.frames += 1
        if not self.episode_catches or self.episode_catches[-1] is not self.record:
            self.episode_catches.append(self.record)
        return self.last_tick

    @property
    def waits_for_episodes(self) -> bool:
        """Recording with a loop the robot can end (lerobot-record, rollout's ``episodic`` strategy): catch
        k is episode k. Otherwise (no dataset, or rollout's ``dagger`` / ``sentry`` whose episodes rotate by
        time) the next catch launches ``pause_s`` after one ends."""
        return self.recording and lerobot_hooks.can_end_episodes()
