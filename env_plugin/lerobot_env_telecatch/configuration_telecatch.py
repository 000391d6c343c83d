"""LeRobot env type ``telecatch``: ``lerobot-eval --env.type=telecatch --env.hand=shadow --env.object=teapot``.

Observation keys map onto LeRobot's names: ``agent_pos`` -> ``observation.state``,
``environment_state`` -> ``observation.environment_state``, ``point_cloud`` ->
``observation.point_cloud`` (LeRobot's ``preprocess_observation`` handles the last one generically).

With ``--env.operator=...`` the env is ``TELEOP_ENV_ID``: the catching env inside the teleoperation wrapper
of the main package (``lerobot_telecatch.daim.operator_env``, which registers that id when LeRobot's plugin
discovery imports ``lerobot_telecatch``). This package refers to the id by name only: it imports nothing
from ``lerobot_telecatch``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from .hands import get_hand
from .object_state import check_object_state, env_state_names

OBS_POINT_CLOUD = "observation.point_cloud"
TELEOP_ENV_ID = "lerobot_telecatch/CatchTeleop-v0"  # registered by lerobot_telecatch.daim.operator_env


def hand_sizes(hand: str) -> tuple[int, int]:
    """(action dim, state dim) of a hand, from its compiled scene (cached)."""
    if hand not in _SIZES_CACHE:
        from .catch_env import make_config
        from .scene import build_scene

        get_hand(hand)  # a clear error for an unknown hand name
        model, idx = build_scene(make_config(hand=hand, object="ball"))
        _SIZES_CACHE[hand] = (model.nu, 6 + len(idx.hand_qpos))
    return _SIZES_CACHE[hand]


_SIZES_CACHE: dict[str, tuple[int, int]] = {}


@EnvConfig.register_subclass("telecatch")
@dataclass
class TelecatchEnvConfig(EnvConfig):
    task: str | None = "Catch-v0"
    fps: int = 60
    hand: str = "shadow"
    object: str = "ball"
    launch_mode: str = "throw"
    episode_length: int = 50
    point_cloud: bool = True
    randomize: bool = True
    render_mode: str = "rgb_array"
    # what observation.environment_state tells about the object (lerobot_env_telecatch/object_state.py):
    # privileged (the sim's pose and velocities, 31) | tracked (a tracker's noisy, late position and its
    # finite-difference velocity, 24) | none (palm and fingertips only, 18). A policy is evaluated in the
    # setting it was trained in (its input shape says which).
    object_state: str = "privileged"
    # Teleoperation (needs lerobot-telecatch: lerobot_telecatch/daim/operator_env.py): a synthetic profile
    # (novice/expert/ideal or a JSON path), "udp[:PORT]" or "replay:PATH" adds observation.teleop_action /
    # teleop_valid / object_dynamics; operator_drives=True executes the operator's action (Tele-Pure).
    # None = no operator.
    operator: str | None = None
    operator_seed: int = 0
    operator_drives: bool = False
    operator_dynamics: str = "sim"
    # With an operator: append one JSON line per step to this file (what the env was sent, what it executed,
    # the operator's reference; lerobot_telecatch/daim/action_log.py). None = no log.
    action_log: str | None = None
    # With a synthetic operator: a goal only the operator knows ("lift": raise the caught object to a seeded
    # height; lerobot_telecatch/daim/intent.py); its goal and progress are in each step's info. None = none.
    intent: str | None = None
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(
        default_factory=lambda: {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "environment_state": OBS_ENV_STATE,
            "point_cloud": OBS_POINT_CLOUD,
        }
    )

    def __post_init__(self):
        if self.action_log and not self.operator:
            raise ValueError(f"action_log={self.action_log!r} records the operator wrapper's steps: set an operator "
                             "too (e.g. --env.operator=novice)")
        if self.intent and not self.operator:
            raise ValueError(f"intent={self.intent!r} is the operator's goal: set an operator too "
                             "(e.g. --env.operator=novice)")
        check_object_state(self.object_state, "--env.object_state")
        n_action, n_state = hand_sizes(self.hand)
        self.features.setdefault(ACTION, PolicyFeature(type=FeatureType.ACTION, shape=(n_action,)))
        self.features.setdefault("agent_pos", PolicyFeature(type=FeatureType.STATE, shape=(n_state,)))
        env_dim = len(env_state_names(self.object_state))
        self.features.setdefault("environment_state", PolicyFeature(type=FeatureType.ENV, shape=(env_dim,)))
        if self.point_cloud:
            self.features.setdefault("point_cloud", PolicyFeature(type=FeatureType.STATE, shape=(1300, 3)))

    @property
    def package_name(self) -> str:
        return "lerobot_env_telecatch"

    @property
    def gym_id(self) -> str:
        if not self.operator:
            return super().gym_id
        import gymnasium as gym

        if TELEOP_ENV_ID not in gym.registry:
            raise ModuleNotFoundError(
                f"operator={self.operator!r} needs the lerobot-telecatch package (pip install lerobot-telecatch): "
                f"it registers the teleoperation env {TELEOP_ENV_ID!r}, which is not registered in this process")
        return TELEOP_ENV_ID

    @property
    def gym_kwargs(self) -> dict:
        return {**self._operator_kwargs(),
            "hand": self.hand,
            "object": self.object,
            "launch_mode": self.launch_mode,
            "episode_steps": self.episode_length,
            "point_cloud": self.point_cloud,
            "randomize": self.randomize,
            "render_mode": self.render_mode,
            "object_state": self.object_state,
        }

    def _operator_kwargs(self) -> dict:
        if not self.operator:
            return {}
        return {"operator": self.operator, "operator_seed": self.operator_seed,
                "operator_drives": self.operator_drives, "operator_dynamics": self.operator_dynamics,
                "action_log": self.action_log, "intent": self.intent}
