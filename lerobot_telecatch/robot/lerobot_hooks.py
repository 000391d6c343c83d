"""Scoped hooks into LeRobot 0.6.1 that let LeRobot's own loops record the catching sim (docs/robot.md).

Why (read in LeRobot 0.6.1; each point is checked by tests/test_robot_hooks.py):
1. ``utils.feature_utils.hw_to_dataset_features`` folds every ``float`` robot feature into one
   ``observation.state`` vector and raises on any tuple that is not a ``(H, W, 1|3)`` camera: the
   collector's ``observation.environment_state`` and ``(1300, 3)`` ``observation.point_cloud`` cannot be
   declared by a Robot at all;
2. ``build_dataset_frame`` fills only 1-D float32 features (value by value, by name) and images: a cloud
   never reaches a dataset frame, nor the policy's input in lerobot-rollout (built by the same function);
3. the record loop and the rollout strategies never tell a Robot that an episode starts or ends, so a sim
   cannot launch one catch per episode on its own;
4. the record loop stores the teleoperator's action, not what the robot executed (a silent glove's
   held command, the float32 rounding a replay must reproduce);
5. a saved episode stays in parquet files whose footers are written only when the writer closes
   (``finalize``, or when a file fills its 100 MB): after a kill -9 no episode is readable and
   ``--resume`` fails (measured: "meta/episodes does not contain any parquet file");
6. a record / episodic-rollout episode lasts ``episode_time_s`` (LeRobot's default 60 s) and its reset
   phase ``reset_time_s`` (60 s) unless the keyboard's "next" key sets ``events["exit_early"]``.

What: (1) and (2) act only on ``ArrayFeature`` values / on the active robot's array keys and hand
everything else to LeRobot's function unchanged (tested equal on stock features). (3) and (4) wrap
``LeRobotDataset.create`` / ``resume`` / ``add_frame`` / ``save_episode`` / ``clear_episode_buffer`` and act
only on datasets whose ``robot_type`` is ``telecatch_sim`` while a ``TelecatchSim`` is active: ``create`` /
``resume`` check the fps (one clear error before anything is written) and hand the episodes to the robot;
``add_frame`` stores the tick's columns with ``core.dataset_schema.make_frame`` (the collector's writer) and
drops the ticks after a catch ended; ``save_episode`` writes the catch's line to
``meta/telecatch_episodes.jsonl`` and launches the next catch; ``clear_episode_buffer`` re-launches it.
(5) our datasets get one data and one episodes-metadata file per episode (``data_files_size_in_mb`` =
``EPISODE_FILE_MB``, LeRobot's own file rotation) and ``save_episode`` closes both writers after each
episode, so every saved episode survives a kill -9 and LeRobot's ``--resume`` continues the dataset.
(6) wraps ``init_keyboard_listener`` where record and the episodic strategy call it, only to keep the
``events`` dict it returns: the robot sets ``exit_early`` (what the "next" key does) when a catch ends
and after its pause between catches, so LeRobot's default episode / reset times fit catches.
Installed once per process when a ``TelecatchSim`` is built, only on the tested LeRobot version
(``core.lerobot_version``); on another version the robot refuses to start with a clear error.
"""
from __future__ import annotations

import inspect
import logging
import sys
import weakref

import numpy as np

from ..core import keys as K
from .features import ArrayFeature

_log = logging.getLogger(__name__)
ROBOT_TYPE = "telecatch_sim"
_ORIGINAL: dict[str, object] = {}
_active: weakref.ref | None = None


# ---- the active robot ------------------------------------------------------------------------------
def set_active(robot) -> None:
    global _active
    _active = weakref.ref(robot)


def clear_active(robot) -> None:
    """The robot is gone: no dataset hook acts for it, and no teleoperator follows its (last) observation."""
    global _active
    if _active is not None and _active() is robot:
        _active = None
        withdraw_observation()


def active_robot(robot_type: str | None = ROBOT_TYPE):
    """The active TelecatchSim when ``robot_type`` is ours, else None."""
    if robot_type != ROBOT_TYPE or _active is None:
        return None
    return _active()


def publish_observation(obs: dict, catch: int, seed: int) -> None:
    """Give the in-process synthetic teleoperator the sim's observation (LeRobot's loops never call
    ``send_feedback``): ``daim.teleoperators.LIVE_SIM``."""
    from lerobot_telecatch.daim import teleoperators

    live = getattr(teleoperators, "LIVE_SIM", None)
    if live is not None:
        live.update(observation=obs, catch=catch, seed=seed)


def withdraw_observation() -> None:
    """Stop the in-process synthetic teleoperator following a sim (the robot disconnected)."""
    from lerobot_telecatch.daim import teleoperators

    getattr(teleoperators, "LIVE_SIM", {}).clear()


# ---- 1, 2: array features --------------------------------------------------------------------------
def hw_to_dataset_features(hw_features: dict, prefix: str, use_video: bool = True) -> dict:
    arrays = {k: v for k, v in hw_features.items() if isinstance(v, ArrayFeature)}
    original = _ORIGINAL["hw_to_dataset_features"]
    if not arrays:
        return original(hw_features, prefix, use_video)
    rest = {k: v for k, v in hw_features.items() if k not in arrays}
    out = original(rest, prefix, use_video) if rest else {}
    for key, feat in arrays.items():
        out[f"{prefix}.{key}"] = _named(f"{prefix}.{key}", feat.spec)
        out.update({name: _named(name, spec) for name, spec in feat.columns.items()})
    return out


def _named(key: str, spec: dict) -> dict:
    """``spec`` with names for every entry of a vector: LeRobot's ``combine_feature_dicts`` rebuilds each
    1-D feature from its names (``None`` raises), so e.g. ``next.success`` is named ``["next.success"]``."""
    spec = dict(spec)
    if spec.get("names") is None and len(spec["shape"]) == 1:
        spec["names"] = [key] if spec["shape"][0] == 1 else [f"{key}_{i}" for i in range(spec["shape"][0])]
    return spec


def build_dataset_frame(ds_features: dict, values: dict, prefix: str) -> dict:
    original = _ORIGINAL["build_dataset_frame"]
    robot = active_robot()
    if robot is None or prefix != "observation":
        return original(ds_features, values, prefix)
    head = f"{prefix}."
    ours = {k for k in ds_features if k.startswith(head) and k[len(head):] in robot.observation_features
            and k[len(head):] in values}
    frame = original({k: v for k, v in ds_features.items() if k not in ours}, values, prefix)
    for key in ours:
        frame[key] = np.asarray(values[key[len(head):]], dtype=np.float32)
    return frame


# ---- 3, 4: episodes and stored columns -------------------------------------------------------------
def _check_fps(robot, fps) -> None:
    if int(round(float(fps))) != robot.config.fps:
        raise ValueError(f"--dataset.fps={fps}: the telecatch_sim robot steps the sim at {robot.config.fps} Hz; "
                         f"record it with --dataset.fps={robot.config.fps}")


EPISODE_FILE_MB = 1e-6  # any episode fills a data file: LeRobot starts a new file for the next one


def _create(cls, *args, **kwargs):
    bound = _CREATE_SIGNATURE.bind(cls, *args, **kwargs)
    robot = active_robot(bound.arguments.get("robot_type"))
    if robot is not None:
        _check_fps(robot, bound.arguments["fps"])
        bound.arguments["data_files_size_in_mb"] = EPISODE_FILE_MB
    dataset = _ORIGINAL["create"](*bound.args, **bound.kwargs)
    if robot is not None:
        robot.attach_dataset(first_catch=0)
    return dataset


def feature_mismatches(stored: dict, robot) -> list[str]:
    """How a dataset's features differ from what ``robot`` records (keys, dtypes, shapes)."""
    from lerobot.utils.constants import DEFAULT_FEATURES

    expected = {**hw_to_dataset_features(robot.action_features, "action"),
                **hw_to_dataset_features(robot.observation_features, "observation")}
    stored = {k: v for k, v in stored.items() if k not in DEFAULT_FEATURES}
    out = [f"{k}: in the dataset, not recorded now" for k in sorted(set(stored) - set(expected))]
    out += [f"{k}: recorded now, not in the dataset" for k in sorted(set(expected) - set(stored))]
    for k in sorted(set(stored) & set(expected)):
        was, now = (stored[k]["dtype"], tuple(stored[k]["shape"])), (expected[k]["dtype"], tuple(expected[k]["shape"]))
        if was != now:
            out.append(f"{k}: {was[0]} {was[1]} in the dataset, {now[0]} {now[1]} now")
    return out


def _resume(cls, *args, **kwargs):
    dataset = _ORIGINAL["resume"](cls, *args, **kwargs)
    robot = active_robot(dataset.meta.robot_type)
    if robot is not None:
        _check_fps(robot, dataset.fps)
        mismatches = feature_mismatches(dataset.features, robot)
        if mismatches:
            raise ValueError(f"--resume: the dataset at {dataset.root} was recorded with other telecatch_sim "
                             f"settings ({'; '.join(mismatches)}); resume with the same --robot.hand / "
                             "--robot.point_cloud / --robot.operator, or record a new dataset")
        robot.attach_dataset(first_catch=dataset.num_episodes)
    return dataset


def tick_columns(features: dict, tick, task: str) -> dict:
    """The dataset columns of one stepped tick, by the collector's ``make_frame`` (its dtypes, its cloud)."""
    from ..core import dataset_schema as schema

    values = schema.make_frame(tick.obs, tick.action, tick.reward, tick.success, tick.done, split=0, task=task)
    return {k: v for k, v in values.items() if k in features}


def _add_frame(self, frame: dict) -> None:
    robot = active_robot(self.meta.robot_type)
    if robot is None:
        return _ORIGINAL["add_frame"](self, frame)
    tick = robot.take_tick()
    if tick is None:
        return None  # the catch is over: the sim holds still and the frame is not stored
    frame = {**frame, **tick_columns(self.features, tick, frame.get("task"))}
    return _ORIGINAL["add_frame"](self, frame)


def _save_episode(self, *args, **kwargs):
    robot = active_robot(self.meta.robot_type)
    if robot is None:
        return _ORIGINAL["save_episode"](self, *args, **kwargs)
    from .catch_log import write_episode_meta

    index = self.num_episodes
    result = _ORIGINAL["save_episode"](self, *args, **kwargs)
    self.writer.close_writer()  # the episode's data file gets its footer: readable after a kill -9
    self.meta._close_writer()   # and its metadata row (flushed, footer written)
    robot.start_next_catch()  # ends the catch first if the loop cut it short
    for record in robot.episode_catches:  # one catch (record, episodic); dagger / sentry may hold several
        write_episode_meta(self.root, index, record, robot.task)
    robot.episode_catches = []
    _clear_episode_end()
    return result


def _clear_episode_buffer(self, *args, **kwargs):
    robot = active_robot(self.meta.robot_type)
    if robot is not None:
        robot.restart_catch()
        robot.episode_catches = []
        _clear_episode_end()
    return _ORIGINAL["clear_episode_buffer"](self, *args, **kwargs)


# ---- 5: episodes end with their catch --------------------------------------------------------------
_events: dict | None = None


def _init_keyboard_listener(*args, **kwargs):
    global _events
    listener, events = _ORIGINAL["init_keyboard_listener"](*args, **kwargs)
    _events = events
    return listener, events


def can_end_episodes() -> bool:
    """True when the running loop reads ``events["exit_early"]`` (record, rollout's episodic strategy)."""
    return _events is not None and "exit_early" in _events


def request_episode_end() -> bool:
    """End the loop's current episode or reset phase at its next tick (the keyboard's "next" key)."""
    if _events is None or "exit_early" not in _events:
        return False
    _events["exit_early"] = True
    return True


def _clear_episode_end() -> None:
    """Between episodes: a request the loop did not consume must not end the next episode at once."""
    if _events is not None and "exit_early" in _events:
        _events["exit_early"] = False


# ---- installation ----------------------------------------------------------------------------------
_CREATE_SIGNATURE: inspect.Signature | None = None


def install() -> None:
    """Install the hooks (once per process); a clear error on an untested LeRobot version."""
    global _CREATE_SIGNATURE
    if _ORIGINAL:
        return
    from ..core.lerobot_version import TESTED_LEROBOT_VERSION, installed_lerobot_version, patch_allowed

    if not patch_allowed("the telecatch_sim robot's dataset hooks"):
        raise RuntimeError(f"telecatch_sim needs LeRobot {TESTED_LEROBOT_VERSION} (its dataset hooks are tested "
                           f"there); LeRobot {installed_lerobot_version()} is installed")
    import lerobot.utils.feature_utils as feature_utils
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    _ORIGINAL["hw_to_dataset_features"] = feature_utils.hw_to_dataset_features
    _ORIGINAL["build_dataset_frame"] = feature_utils.build_dataset_frame
    _rebind(feature_utils.hw_to_dataset_features, hw_to_dataset_features)
    _rebind(feature_utils.build_dataset_frame, build_dataset_frame)
    import lerobot.utils.keyboard_input as keyboard_input

    _ORIGINAL["init_keyboard_listener"] = keyboard_input.init_keyboard_listener
    _rebind(keyboard_input.init_keyboard_listener, _init_keyboard_listener)
    _CREATE_SIGNATURE = inspect.signature(LeRobotDataset.create.__func__)
    for name, hook in (("add_frame", _add_frame), ("save_episode", _save_episode),
                       ("clear_episode_buffer", _clear_episode_buffer)):
        _ORIGINAL[name] = getattr(LeRobotDataset, name)
        setattr(LeRobotDataset, name, hook)
    for name, hook in (("create", _create), ("resume", _resume)):
        _ORIGINAL[name] = getattr(LeRobotDataset, name).__func__
        setattr(LeRobotDataset, name, classmethod(hook))


def _rebind(original, replacement) -> None:
    """Replace ``original`` in every loaded LeRobot module that imported it by name (record, the rollout
    strategies and inference engines, dataset feature aggregation)."""
    for name, module in list(sys.modules.items()):
        if (name == "lerobot" or name.startswith("lerobot.")) and module is not None:
            for attr, value in list(vars(module).items()):
                if value is original:
                    setattr(module, attr, replacement)


def installed() -> bool:
    return bool(_ORIGINAL)
