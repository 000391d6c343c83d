"""LeRobot ``Teleoperator`` types (registered on import; ``lerobot_telecatch.plugins`` imports this):

  ``--teleop.type=telecatch_glove_udp``     a glove streaming protocol v1 over UDP (127.0.0.1 by default)
  ``--teleop.type=telecatch_glove_replay``  a recorded glove stream (``replay.py``)
  ``--teleop.type=telecatch_synthetic``     the synthetic operator (needs the env observation: pass it
                                            with ``send_feedback({"observation": obs})`` every tick)

Each retargets to ``--teleop.hand`` and returns the env's normalised action as
``{"<actuator>.pos": value, ..., "teleop_valid": 0/1}``. ``make_env_operator`` gives the same sources
to the env wrapper (``operator_env.OperatorWrapper``) as ``reference(observation)``.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.teleoperators.teleoperator import Teleoperator

from ..core.keys import TELEOP_VALID
from .glove_protocol import GloveFrame
from .glove_udp import DEFAULT_HOST, DEFAULT_PORT, GloveUDPReceiver
from .replay import GloveReplay
from .retarget import HumanCalibration, Retargeter, WristCalibration, WristPose
from .synthetic_operator import SyntheticOperator

_log = logging.getLogger(__name__)
VALID_KEY = TELEOP_VALID


def episode_seed(operator_seed: int, env_seed: int | None) -> int | None:
    """The operator's seed for one episode: a pure function of (operator_seed, env reset seed)."""
    if env_seed is None:
        return None
    return int(np.random.SeedSequence([int(operator_seed) & 0xFFFFFFFF, int(env_seed) & 0xFFFFFFFF])
               .generate_state(1)[0])
# The newest tick of an in-process ``telecatch_sim`` robot (``lerobot_telecatch.robot``), which publishes
# {"observation": env obs, "catch": index, "seed": env seed} every tick: LeRobot's record / teleoperate
# loops never call ``send_feedback``, so the synthetic operator reads it from here when not fed.
LIVE_SIM: dict = {}


@lru_cache(maxsize=8)
def hand_layout(hand: str) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, float]:
    """(actuator names, ctrl low, ctrl high, control Hz) of a hand in the catching scene."""
    from lerobot_env_telecatch.catch_env import make_config
    from lerobot_env_telecatch.scene import build_scene

    cfg = make_config(hand=hand, object="ball")
    _, idx = build_scene(cfg)
    return tuple(idx.actuator_names), idx.ctrl_low.copy(), idx.ctrl_high.copy(), float(cfg.control_hz)


def retargeter_for(hand: str, motion_scale: float = 1.0) -> Retargeter:
    names, low, high, _ = hand_layout(hand)
    return Retargeter(hand, list(names), low, high, HumanCalibration(), WristCalibration(motion_scale=motion_scale))


def frame_action(retargeter: Retargeter, frame: GloveFrame) -> np.ndarray:
    wrist = WristPose(frame.wrist_pos, frame.wrist_quat) if frame.has_wrist else None
    return retargeter.action(frame.angles, wrist)


# ---- reference sources for the env wrapper -----------------------------------------------------------

class SyntheticReference:
    def __init__(self, profile: str, env, seed: int):
        self.operator = SyntheticOperator.for_env(profile, env, seed=seed)

    def reset(self, seed: int | None) -> None:
        self.operator.reset(seed)

    def reference(self, observation: dict) -> np.ndarray:
        return self.operator.act(observation)

    def set_intent(self, follower) -> None:
        self.operator.set_intent(follower)


class UDPReference:
    def __init__(self, env, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST, timeout_s: float = 0.1):
        self.receiver = GloveUDPReceiver(host, port, timeout_s)
        self.retargeter = Retargeter.for_env(env)

    def reset(self, seed: int | None) -> None:
        pass

    def reference(self, observation: dict) -> np.ndarray | None:
        frame = self.receiver.poll()
        return None if frame is None else frame_action(self.retargeter, frame)

    def close(self) -> None:
        self.receiver.close()


class ReplayReference:
    """A recorded stream played on the env's clock (tick / control_hz), from the start each episode."""

    def __init__(self, env, path: str, loop: bool = True, timeout_s: float = 0.1):
        self.replay = GloveReplay(path, loop=loop)
        self.retargeter = Retargeter.for_env(env)
        self.dt = 1.0 / env.unwrapped.cfg.control_hz
        self.timeout_s = timeout_s
        self.tick = 0
        self._last: tuple[float, int] | None = None

    def reset(self, seed: int | None) -> None:
        self.tick = 0

    def reference(self, observation: dict) -> np.ndarray | None:
        t = self.tick * self.dt
        self.tick += 1
        frame = self.replay.frame_at(t)
        return None if frame is None else frame_action(self.retargeter, frame)


def make_env_operator(spec: str, env, seed: int = 0):
    """``novice`` / ``expert`` / ``ideal`` / a profile JSON path, ``udp[:PORT]``, or ``replay:PATH``."""
    if spec == "udp" or spec.startswith("udp:"):
        port = int(spec.split(":", 1)[1]) if ":" in spec else DEFAULT_PORT
        return UDPReference(env, port=port)
    if spec.startswith("replay:"):
        return ReplayReference(env, spec.split(":", 1)[1])
    return SyntheticReference(spec, env, seed)


# ---- LeRobot Teleoperator types ----------------------------------------------------------------------

@dataclass(kw_only=True)
class _HandTeleopConfig(TeleoperatorConfig):
    hand: str = "shadow"


@TeleoperatorConfig.register_subclass("telecatch_glove_udp")
@dataclass(kw_only=True)
class GloveUDPTeleoperatorConfig(_HandTeleopConfig):
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT
    timeout_s: float = 0.1
    motion_scale: float = 1.0


@TeleoperatorConfig.register_subclass("telecatch_glove_replay")
@dataclass(kw_only=True)
class GloveReplayTeleoperatorConfig(_HandTeleopConfig):
    path: str = ""
    loop: bool = True


@TeleoperatorConfig.register_subclass("telecatch_synthetic")
@dataclass(kw_only=True)
class SyntheticTeleoperatorConfig(_HandTeleopConfig):
    profile: str = "novice"
    seed: int = 0


class _RetargetingTeleoperator(Teleoperator):
    """Shared plumbing: actuator-named features, connection state, no calibration file."""

    def __init__(self, config: _HandTeleopConfig):
        super().__init__(config)
        self.config = config
        names, self.low, self.high, self.control_hz = hand_layout(config.hand)
        self.actuator_names = list(names)
        self._connected = False

    @property
    def action_features(self) -> dict:
        return {**{f"{n}.pos": float for n in self.actuator_names}, VALID_KEY: float}

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:  # glove calibration is HumanCalibration.from_poses (open hand + fist)
        pass

    def configure(self) -> None:
        pass

    def send_feedback(self, feedback: dict) -> None:
        pass

    def _as_action(self, action: np.ndarray | None) -> dict:
        if action is None:
            return {**{f"{n}.pos": 0.0 for n in self.actuator_names}, VALID_KEY: 0.0}
        return {**{f"{n}.pos": float(v) for n, v in zip(self.actuator_names, action)}, VALID_KEY: 1.0}

    def disconnect(self) -> None:
        self._connected = False


class GloveUDPTeleoperator(_RetargetingTeleoperator):
    config_class = GloveUDPTeleoperatorConfig
    name = "telecatch_glove_udp"

    def connect(self, calibrate: bool = True) -> None:
        cfg = self.config
        self.receiver = GloveUDPReceiver(cfg.host, cfg.port, cfg.timeout_s)
        self.retargeter = retargeter_for(cfg.hand, cfg.motion_scale)
        self._connected = True

    def get_action(self) -> dict:
        frame = self.receiver.poll()
        return self._as_action(None if frame is None else frame_action(self.retargeter, frame))

    def disconnect(self) -> None:
        if self._connected:
            self.receiver.close()
        self._connected = False


class GloveReplayTeleoperator(_RetargetingTeleoperator):
    config_class = GloveReplayTeleoperatorConfig
    name = "telecatch_glove_replay"

    def connect(self, calibrate: bool = True) -> None:
        import time

        self.replay = GloveReplay(self.config.path, loop=self.config.loop)
        self.retargeter = retargeter_for(self.config.hand)
        self._t0 = time.monotonic()
        self._connected = True

    def get_action(self) -> dict:
        import time

        frame = self.replay.frame_at(time.monotonic() - self._t0)
        return self._as_action(None if frame is None else frame_action(self.retargeter, frame))


class SyntheticTeleoperator(_RetargetingTeleoperator):
    config_class = SyntheticTeleoperatorConfig
    name = "telecatch_synthetic"

    def connect(self, calibrate: bool = True) -> None:
        self.operator = SyntheticOperator(self.config.profile, self.config.hand, self.actuator_names, self.low,
                                          self.high, seed=self.config.seed, control_hz=self.control_hz)
        self._observation: dict | None = None
        self._fed, self._catch = False, None  # fed by send_feedback, or following LIVE_SIM's catches
        self._connected = True

    def send_feedback(self, feedback: dict) -> None:
        """``{"observation": env_observation}`` (and ``{"reset": seed}`` at an episode start)."""
        self._fed = True
        if "reset" in feedback:
            self.operator.reset(feedback["reset"])
        if "observation" in feedback:
            self._observation = feedback["observation"]

    def get_action(self) -> dict:
        if not self._fed and LIVE_SIM:
            self._follow_live_sim()
        if self._observation is None:
            return self._as_action(None)
        return self._as_action(self.operator.act(self._observation))

    def _follow_live_sim(self) -> None:
        """Act on the in-process sim's newest observation; re-seed at each new catch (as the env wrapper does)."""
        if LIVE_SIM["catch"] != self._catch:
            self._catch = LIVE_SIM["catch"]
            self.operator.reset(episode_seed(self.config.seed, LIVE_SIM["seed"]))
        self._observation = LIVE_SIM["observation"]


# LeRobot's make_teleoperator_from_config looks types up by config class: map ours
TELEOPERATOR_CLASSES = {GloveUDPTeleoperatorConfig: GloveUDPTeleoperator,
                        GloveReplayTeleoperatorConfig: GloveReplayTeleoperator,
                        SyntheticTeleoperatorConfig: SyntheticTeleoperator}


def make_teleoperator(config: TeleoperatorConfig) -> Teleoperator:
    return TELEOPERATOR_CLASSES[type(config)](config)
