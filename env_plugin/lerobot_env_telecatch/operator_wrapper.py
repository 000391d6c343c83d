"""Attach a teleoperator to the catching env: its reference action becomes part of the observation.

``lerobot-eval --env.type=telecatch --env.operator=novice`` builds the gym id ``CatchTeleop-v0``
(registered here), i.e. ``TelecatchEnv`` inside ``OperatorWrapper``. Extra observation keys (LeRobot's
``preprocess_observation`` turns each into ``observation.<key>``; they are not policy inputs):

  ``teleop_action``    (A,) the operator's reference, normalised env action in [-1, 1] (0 when silent)
  ``teleop_valid``     (1,) 1.0 = a fresh reference, 0.0 = none (a silent glove)
  ``object_dynamics``  (6,) object linear (m/s) and angular (rad/s) velocity, world frame: the sim's
                       (``operator_dynamics="sim"``) or finite differences of the observed pose
                       (``"estimate"``, for a policy that is not given privileged state)

Operators: a synthetic profile name or JSON path (``novice``, ``expert``, ``ideal``), ``udp`` /
``udp:PORT`` (a live glove, protocol v1 on 127.0.0.1), ``replay:PATH`` (a recorded glove stream).
With ``operator_drives=True`` the env executes the operator's reference instead of the policy's action
(Tele-Pure through ``lerobot-eval``; the policy then only has to load). The operator code lives in
``lerobot_telecatch.daim`` and is imported only when an operator is attached.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np

TELEOP_ENV_ID = "lerobot_env_telecatch/CatchTeleop-v0"
TELEOP_ENTRY_POINT = "lerobot_env_telecatch.operator_wrapper:make_teleop_env"
DYNAMICS_SOURCES = ("sim", "estimate")


def register() -> None:
    if TELEOP_ENV_ID not in gym.registry:
        gym.register(id=TELEOP_ENV_ID, entry_point=TELEOP_ENTRY_POINT, max_episode_steps=None,
                     disable_env_checker=True)


def episode_seed(operator_seed: int, env_seed: int | None) -> int | None:
    """The operator's seed for one episode: a pure function of (operator_seed, env reset seed)."""
    if env_seed is None:
        return None
    return int(np.random.SeedSequence([int(operator_seed) & 0xFFFFFFFF, int(env_seed) & 0xFFFFFFFF])
               .generate_state(1)[0])


class VelocityEstimator:
    """Object linear/angular velocity from successive positions and quaternions (finite differences,
    exponentially smoothed): the dynamics DAIM needs when the state is not privileged."""

    def __init__(self, dt: float, smoothing: float = 0.5):
        self.dt, self.smoothing = dt, smoothing
        self.reset()

    def reset(self) -> None:
        self.prev_pos = self.prev_quat = None
        self.lin = np.zeros(3)
        self.ang = np.zeros(3)

    def update(self, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        pos, quat = np.asarray(pos, float), np.asarray(quat, float)
        if self.prev_pos is not None:
            lin = (pos - self.prev_pos) / self.dt
            dq = _quat_mul(quat, _quat_conj(self.prev_quat))
            if dq[0] < 0:
                dq = -dq
            angle = 2.0 * np.arctan2(np.linalg.norm(dq[1:]), dq[0])
            axis = dq[1:] / (np.linalg.norm(dq[1:]) + 1e-12)
            ang = axis * angle / self.dt
            a = self.smoothing
            self.lin = a * self.lin + (1 - a) * lin
            self.ang = a * self.ang + (1 - a) * ang
        self.prev_pos, self.prev_quat = pos, quat
        return np.concatenate([self.lin, self.ang])


def _quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def _quat_conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


def make_operator(spec: str, env, seed: int = 0):
    """An object with ``reset(seed)`` and ``reference(observation) -> (action (A,) or None)``."""
    from lerobot_telecatch.daim.teleoperators import make_env_operator

    return make_env_operator(spec, env, seed=seed)


class OperatorWrapper(gym.Wrapper):
    def __init__(self, env: gym.Env, operator: str, operator_seed: int = 0, operator_drives: bool = False,
                 operator_dynamics: str = "sim"):
        super().__init__(env)
        if operator_dynamics not in DYNAMICS_SOURCES:
            raise ValueError(f"operator_dynamics={operator_dynamics!r}; expected one of {DYNAMICS_SOURCES}")
        base = env.unwrapped
        self.operator_spec = operator
        self.operator_seed = operator_seed
        self.operator_drives = operator_drives
        self.operator_dynamics = operator_dynamics
        self.operator = make_operator(operator, env, seed=operator_seed)
        n = base.n_actions
        spaces = dict(env.observation_space.spaces)
        spaces["teleop_action"] = gym.spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        spaces["teleop_valid"] = gym.spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        spaces["object_dynamics"] = gym.spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)
        self.observation_space = gym.spaces.Dict(spaces)
        self.estimator = VelocityEstimator(1.0 / base.cfg.control_hz)
        self._reference = np.zeros(n, dtype=np.float32)
        self._valid = False

    def _augment(self, obs: dict) -> dict:
        ref = self.operator.reference(obs)
        self._valid = ref is not None and bool(np.isfinite(ref).all())
        self._reference = (np.clip(ref, -1.0, 1.0).astype(np.float32) if self._valid
                           else np.zeros_like(self._reference))
        env_state = np.asarray(obs["environment_state"], dtype=np.float64)
        if self.operator_dynamics == "sim":
            dyn = env_state[7:13]
        else:
            dyn = self.estimator.update(env_state[0:3], env_state[3:7])
        out = dict(obs)
        out["teleop_action"] = self._reference.copy()
        out["teleop_valid"] = np.array([1.0 if self._valid else 0.0], dtype=np.float32)
        out["object_dynamics"] = dyn.astype(np.float32)
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.operator.reset(episode_seed(self.operator_seed, seed))
        self.estimator.reset()
        return self._augment(obs), info

    def step(self, action):
        if self.operator_drives and self._valid:
            action = self._reference
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        info["teleop_valid"] = self._valid
        info["teleop_drove"] = bool(self.operator_drives and self._valid)
        return self._augment(obs), reward, terminated, truncated, info

    def close(self):
        closer = getattr(self.operator, "close", None)
        if closer is not None:
            closer()
        return super().close()


def make_teleop_env(operator: str = "novice", operator_seed: int = 0, operator_drives: bool = False,
                    operator_dynamics: str = "sim", **env_kwargs) -> OperatorWrapper:
    from .catch_env import TelecatchEnv

    return OperatorWrapper(TelecatchEnv(**env_kwargs), operator, operator_seed, operator_drives, operator_dynamics)


register()
