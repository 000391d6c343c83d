"""Attach a teleoperator to the catching env: its reference action becomes part of the observation.

``lerobot-eval --env.type=telecatch --env.operator=novice`` builds the gym id ``TELEOP_ENV_ID``
(``lerobot_telecatch/CatchTeleop-v0``, registered when ``lerobot_telecatch.daim`` is imported: LeRobot's
plugin discovery does it through ``lerobot_telecatch.plugins``), i.e. ``TelecatchEnv`` inside
``OperatorWrapper``. Extra observation keys (LeRobot's ``preprocess_observation`` turns each into
``observation.<key>``; they are not policy inputs):

  ``teleop_action``    (A,) the operator's reference, normalised env action in [-1, 1] (0 when silent)
  ``teleop_valid``     (1,) 1.0 = a fresh reference, 0.0 = none (a silent glove)
  ``object_dynamics``  (6,) object linear (m/s) and angular (rad/s) velocity, world frame: the sim's
                       (``operator_dynamics="sim"``) or finite differences of the observed pose
                       (``"estimate"``, for a policy that is not given privileged state; NaN = unknown
                       until two poses were seen, which the DAIM hook maps to alpha = 0: the policy alone)
  ``object_relative``  (4,) object-palm distance (m) and the object's velocity in the palm's frame (m/s,
                       finite differences, NaN until two were seen; ``RelativeMotion``): what the
                       ``handover``, ``guarded``, ``steady``, ``anchored`` and ``adaptive`` mixers read to tell "secure in the hand" from "in flight"

In the env's ``object_state="tracked"`` / ``"none"`` settings (lerobot_env_telecatch/object_state.py) the
simulator's object state never reaches DAIM: ``object_dynamics`` is the tracker's finite-difference velocity
with the angular velocity a tracker does not give counted as 0 (``tracked``), or unknown (NaN: the policy
alone, ``none``), and ``object_relative`` comes from the tracked position (NaN with ``none``), whatever
``operator_dynamics`` says. The synthetic operator still sees the real object (a person looks at the scene):
it is given the simulator's state.

Operators: a synthetic profile name or JSON path (``novice``, ``expert``, ``ideal``), ``udp`` /
``udp:PORT`` (a live glove, protocol v1 on 127.0.0.1), ``replay:PATH`` (a recorded glove stream).
With ``operator_drives=True`` the env executes the operator's reference instead of the policy's action
(Tele-Pure through ``lerobot-eval``; the policy then only has to load). ``action_log=PATH`` appends one
JSON line per step (``action_log.py``): what the env was sent, what it executed, and the reference.
``intent=lift`` gives a synthetic operator a per-episode goal only it knows (``intent.py``); ``info`` then
carries ``intent_goal`` (m) and ``intent_active`` (the operator believes the object secure and pursues it).
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from lerobot_env_telecatch.configuration_telecatch import TELEOP_ENV_ID
from lerobot_env_telecatch.object_state import TRACKED_POS, TRACKED_VEL

from ..core.geometry import quat_conj, quat_mul, rotation_vector
from ..core.keys import ENV_STATE, OBJECT_DYNAMICS, OBJECT_RELATIVE, TELEOP_ACTION, TELEOP_VALID
from .action_log import ActionLog
from .intent import IntentFollower, get_intent
from .operator_models import OBJ_POS
from .teleoperators import episode_seed, make_env_operator  # noqa: F401  (episode_seed: re-exported)

TELEOP_ENTRY_POINT = "lerobot_telecatch.daim.operator_env:make_teleop_env"
DYNAMICS_SOURCES = ("sim", "estimate")


def register() -> None:
    """Register ``TELEOP_ENV_ID`` with gymnasium (idempotent)."""
    if TELEOP_ENV_ID not in gym.registry:
        gym.register(id=TELEOP_ENV_ID, entry_point=TELEOP_ENTRY_POINT, max_episode_steps=None,
                     disable_env_checker=True)


def smoothed(previous: np.ndarray, raw: np.ndarray, smoothing: float) -> np.ndarray:
    """Exponential smoothing of a finite-difference estimate; the first one (``previous`` still NaN) is taken
    as it is."""
    if np.isnan(previous).any():
        return raw
    return smoothing * previous + (1 - smoothing) * raw


class VelocityEstimator:
    """Object linear/angular velocity (6,) from successive positions and quaternions (finite differences,
    exponentially smoothed): the dynamics DAIM needs when the state is not privileged.

    Unknown (NaN) until two poses were seen; the first difference then starts the smoothed estimate (a
    zero start would claim an object at rest, i.e. DAIM's largest alpha_max, while it flies)."""

    def __init__(self, dt: float, smoothing: float = 0.5):
        self.dt, self.smoothing = dt, smoothing
        self.reset()

    def reset(self) -> None:
        self.prev_pos = self.prev_quat = None
        self.velocity = np.full(6, np.nan)  # (6,) lin (m/s), ang (rad/s)

    def update(self, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        pos, quat = np.asarray(pos, float), np.asarray(quat, float)
        if self.prev_pos is not None:
            lin = (pos - self.prev_pos) / self.dt
            ang = rotation_vector(quat_mul(quat, quat_conj(self.prev_quat))) / self.dt
            self.velocity = smoothed(self.velocity, np.concatenate([lin, ang]), self.smoothing)
        self.prev_pos, self.prev_quat = pos, quat
        return self.velocity.copy()


class RelativeMotion:
    """(4,) object-palm distance (m) and the object's velocity in the palm's frame (m/s): finite differences
    of R_palm^T (p_object - p_palm), exponentially smoothed as ``VelocityEstimator``; velocity NaN until two
    were seen. In the palm's frame a held object is at rest even while the hand turns (in the world frame a
    rigidly held cup 9 cm from the palm reads ~0.3-0.6 m/s when the wrist rotates at 3-6 rad/s). The palm's
    pose is the hand's forward kinematics (proprioception), not privileged object state."""

    def __init__(self, dt: float, smoothing: float = 0.5):
        self.dt, self.smoothing = dt, smoothing
        self.reset()

    def reset(self) -> None:
        self.prev: np.ndarray | None = None
        self.velocity = np.full(3, np.nan)

    def update(self, object_pos: np.ndarray, palm_pos: np.ndarray, palm_rot: np.ndarray) -> np.ndarray:
        """``palm_rot`` (3, 3): the palm frame's axes in world coordinates (MuJoCo's ``site_xmat``)."""
        rel = np.asarray(palm_rot, float).reshape(3, 3).T @ (np.asarray(object_pos, float) - np.asarray(palm_pos, float))
        if self.prev is not None:
            self.velocity = smoothed(self.velocity, (rel - self.prev) / self.dt, self.smoothing)
        self.prev = rel
        return np.concatenate([[np.linalg.norm(rel)], self.velocity])


def make_operator(spec: str, env, seed: int = 0):
    """An object with ``reset(seed)`` and ``reference(observation) -> (action (A,) or None)``."""
    return make_env_operator(spec, env, seed=seed)


class OperatorWrapper(gym.Wrapper):
    def __init__(self, env: gym.Env, operator: str, operator_seed: int = 0, operator_drives: bool = False,
                 operator_dynamics: str = "sim", action_log: str | None = None, intent: str | None = None):
        super().__init__(env)
        if operator_dynamics not in DYNAMICS_SOURCES:
            raise ValueError(f"operator_dynamics={operator_dynamics!r}; expected one of {DYNAMICS_SOURCES}")
        base = env.unwrapped
        self.operator_spec = operator
        self.operator_seed = operator_seed
        self.operator_drives = operator_drives
        self.operator_dynamics = operator_dynamics
        self.object_state = getattr(base.cfg, "object_state", "privileged")
        self.operator = make_operator(operator, env, seed=operator_seed)
        self.intent = get_intent(intent)
        if self.intent is not None and not hasattr(self.operator, "set_intent"):
            raise ValueError(f"intent={intent!r} needs a synthetic operator (a profile name or JSON path); "
                             f"operator={operator!r} cannot be given a goal")
        self._follower: IntentFollower | None = None
        n = base.n_actions
        spaces = dict(env.observation_space.spaces)
        spaces[TELEOP_ACTION] = gym.spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        spaces[TELEOP_VALID] = gym.spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        spaces[OBJECT_DYNAMICS] = gym.spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)
        spaces[OBJECT_RELATIVE] = gym.spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float32)
        self.observation_space = gym.spaces.Dict(spaces)
        self.estimator = VelocityEstimator(1.0 / base.cfg.control_hz)
        self.relative = RelativeMotion(1.0 / base.cfg.control_hz)
        self.action_log = ActionLog(action_log) if action_log else None
        self._reference = np.zeros(n, dtype=np.float32)
        self._valid = False

    def _augment(self, obs: dict) -> dict:
        base = self.env.unwrapped
        seen = (obs if self.object_state == "privileged"
                else {**obs, ENV_STATE: base.environment_state().astype(np.float32)})
        ref = self.operator.reference(seen)  # the operator sees the real scene
        self._valid = ref is not None and bool(np.isfinite(ref).all())
        self._reference = (np.clip(ref, -1.0, 1.0).astype(np.float32) if self._valid
                           else np.zeros_like(self._reference))
        observed = np.asarray(obs[ENV_STATE], dtype=np.float64)  # what the policy is given
        out = dict(obs)
        out[TELEOP_ACTION] = self._reference.copy()
        out[TELEOP_VALID] = np.array([1.0 if self._valid else 0.0], dtype=np.float32)
        out[OBJECT_DYNAMICS] = self._dynamics(observed).astype(np.float32)
        if self.object_state == "none":
            out[OBJECT_RELATIVE] = np.full(4, np.nan, dtype=np.float32)
        else:
            obj_pos = observed[TRACKED_POS] if self.object_state == "tracked" else observed[OBJ_POS]
            # the palm's pose: the hand's forward kinematics (proprioception, in every setting)
            palm_pos, palm_rot = base.data.site_xpos[base.idx.palm_site], base.data.site_xmat[base.idx.palm_site]
            out[OBJECT_RELATIVE] = self.relative.update(obj_pos, palm_pos, palm_rot).astype(np.float32)
        return out

    def _dynamics(self, observed: np.ndarray) -> np.ndarray:
        """(6,) object linear and angular velocity for DAIM from the observed ``environment_state``."""
        if self.object_state == "tracked":
            return np.concatenate([observed[TRACKED_VEL], np.zeros(3)])  # a tracker gives no spin: counted as 0
        if self.object_state == "none":
            return np.full(6, np.nan)                                    # unknown: the policy alone
        if self.operator_dynamics == "sim":
            return observed[7:13]
        return self.estimator.update(observed[0:3], observed[3:7])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.operator.reset(episode_seed(self.operator_seed, seed))
        self.estimator.reset()
        self.relative.reset()
        if self.intent is not None:
            self._follower = IntentFollower(self.intent, self.intent.goal(seed), 1.0 / self.env.unwrapped.cfg.control_hz)
            self.operator.set_intent(self._follower)
        if self.action_log is not None:
            self.action_log.new_episode(seed)
        return self._augment(obs), info

    def step(self, action):
        drove = bool(self.operator_drives and self._valid)
        executed = self._reference if drove else action
        if self.action_log is not None:
            self.action_log.write(sent=action, executed=executed, reference=self._reference, valid=self._valid)
        obs, reward, terminated, truncated, info = self.env.step(executed)
        info = dict(info)
        info["teleop_valid"] = self._valid
        info["teleop_drove"] = drove
        if self._follower is not None:
            info["intent_goal"] = self._follower.goal_m
            info["intent_active"] = self._follower.active
        return self._augment(obs), reward, terminated, truncated, info

    @property
    def task(self) -> str:
        """The env's ``task_description``. LeRobot 0.6.1's eval probes every sub-env for ``task`` too, and a
        worker of an async vector env (``--eval.batch_size`` > 1) dies on a missing attribute."""
        return self.env.unwrapped.task_description

    def close(self):
        closer = getattr(self.operator, "close", None)
        if closer is not None:
            closer()
        if self.action_log is not None:
            self.action_log.close()
        return super().close()


def make_teleop_env(operator: str = "novice", operator_seed: int = 0, operator_drives: bool = False,
                    operator_dynamics: str = "sim", action_log: str | None = None, intent: str | None = None,
                    **env_kwargs) -> OperatorWrapper:
    from lerobot_env_telecatch.catch_env import TelecatchEnv

    return OperatorWrapper(TelecatchEnv(**env_kwargs), operator, operator_seed, operator_drives,
                           operator_dynamics, action_log, intent)


register()
