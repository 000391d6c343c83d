"""``TelecatchEnv``: a dexterous hand on a moving base catches a launched object (gymnasium API)."""
from __future__ import annotations

import os
from dataclasses import replace

import gymnasium as gym
import mujoco
import numpy as np

from . import sim_state as S
from .actions import to_ctrl, validate_action
from .config import CatchConfig, LaunchConfig
from .objects.base import ObjectModel
from .point_cloud import CameraConfig, DepthCamera
from .randomization import (NominalParams, apply_episode_params, noisy_joint_positions, sample_episode_params,
                            sample_launch)
from .rewards import RewardCoefficients, reward_terms, total_reward, weighted_terms
from .scene import N_BASE, build_scene
from .success import is_dropped, is_holding, is_success, object_palm_distance, update_hold_streak

ENV_STATE_NAMES = (
    [f"object_pos_{a}" for a in "xyz"] + [f"object_quat_{a}" for a in "wxyz"]
    + [f"object_lin_vel_{a}" for a in "xyz"] + [f"object_ang_vel_{a}" for a in "xyz"]
    + [f"palm_pos_{a}" for a in "xyz"]
    + [f"{f}_tip_pos_{a}" for f in ("thumb", "index", "middle", "ring", "little") for a in "xyz"]
)
ENV_STATE_DIM = len(ENV_STATE_NAMES)  # 31


def make_config(hand: str = "shadow", object: str = "ball", launch_mode: str | None = None,
                episode_steps: int | None = None, point_cloud: bool | None = None,
                randomize: bool | None = None, config: CatchConfig | None = None) -> CatchConfig:
    cfg = config if config is not None else CatchConfig()
    cfg = replace(cfg, hand=hand, object=object)
    if launch_mode is not None:
        cfg = replace(cfg, launch=replace(cfg.launch, mode=launch_mode))
    if episode_steps is not None:
        cfg = replace(cfg, episode_steps=episode_steps)
    if point_cloud is not None:
        cfg = replace(cfg, point_cloud=point_cloud)
    if randomize is not None:
        cfg = replace(cfg, randomization=replace(cfg.randomization, enabled=randomize))
    return cfg


class TelecatchEnv(gym.Env):
    """Catch a free-falling or thrown object with a palm-up dexterous hand.

    Observation (dict): ``agent_pos`` = base qpos (6) + hand joint qpos (J); ``environment_state`` =
    object pos/quat/lin-vel/ang-vel, palm pos, 5 fingertip positions (31, names in ENV_STATE_NAMES);
    ``point_cloud`` = (n_points, 3) depth-camera points in the world frame (m).
    Action: normalised targets in [-1, 1] for the 6 base joints (x, y, z, roll, pitch, yaw) then
    every hand actuator; 0 = the middle of each actuator's range.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, hand: str = "shadow", object: str | ObjectModel = "ball", launch_mode: str | None = None,
                 episode_steps: int | None = None, point_cloud: bool | None = None, randomize: bool | None = None,
                 render_mode: str | None = "rgb_array", config: CatchConfig | None = None,
                 camera: CameraConfig = CameraConfig(), reward_coefficients: RewardCoefficients = RewardCoefficients()):
        obj_model = object if isinstance(object, ObjectModel) else None
        obj_name = object.name if obj_model is not None else object
        self.cfg = make_config(hand, obj_name, launch_mode, episode_steps, point_cloud, randomize, config)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}; expected 'rgb_array' or None")
        self.render_mode = render_mode
        self.model, self.idx = build_scene(self.cfg, obj_model)
        self.data = mujoco.MjData(self.model)
        self.nominal = NominalParams.from_model(self.model)
        self.coeffs = reward_coefficients
        self.camera = DepthCamera(self.idx, self.cfg.n_points, camera) if self.cfg.point_cloud else None
        self.n_actions = self.model.nu
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(self.n_actions,), dtype=np.float32)
        n_state = N_BASE + len(self.idx.hand_qpos)
        spaces = {
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, shape=(n_state,), dtype=np.float32),
            "environment_state": gym.spaces.Box(-np.inf, np.inf, shape=(ENV_STATE_DIM,), dtype=np.float32),
        }
        if self.cfg.point_cloud:
            spaces["point_cloud"] = gym.spaces.Box(-np.inf, np.inf, shape=(self.cfg.n_points, 3), dtype=np.float32)
        self.observation_space = gym.spaces.Dict(spaces)
        self._renderer = None
        self._max_episode_steps = self.cfg.episode_steps  # read by lerobot-eval through env.call
        self._reset_state()

    @property
    def task_description(self) -> str:
        """Natural-language task (LeRobot's eval passes it to language-conditioned policies)."""
        return self.idx.obj.task

    # ---- names, for datasets and docs
    @property
    def state_names(self) -> list[str]:
        return list(self.idx.joint_names)

    @property
    def action_names(self) -> list[str]:
        return list(self.idx.actuator_names)

    def _reset_state(self) -> None:
        self.step_count = 0
        self.hold_streak = 0
        self.dropped = False
        self.palm_z0 = 0.0
        self.target_quat = np.array([1.0, 0, 0, 0])
        self.last_launch = None
        self.episode_params = None

    # ---- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        self._reset_state()
        m, d, idx = self.model, self.data, self.idx
        self.episode_params = sample_episode_params(rng, self.cfg.randomization)
        apply_episode_params(m, self.nominal, idx, self.episode_params)
        mujoco.mj_resetData(m, d)
        mid_ctrl = 0.5 * (idx.ctrl_low + idx.ctrl_high)
        d.ctrl[:] = mid_ctrl
        d.ctrl[:N_BASE] = 0.0
        jr = m.jnt_range[idx.hand_joint_ids]
        nominal_q = 0.5 * (jr[:, 0] + jr[:, 1])
        noise = self.cfg.randomization.joint_position_noise if self.cfg.randomization.enabled else 0.0
        d.qpos[idx.hand_qpos] = noisy_joint_positions(rng, nominal_q, jr[:, 0], jr[:, 1], noise)
        d.qpos[idx.object_qpos: idx.object_qpos + 3] = [0.0, 0.0, -5.0]  # parked while the palm is located
        mujoco.mj_forward(m, d)
        launch_cfg = self.cfg.launch if not (options and "launch" in options) else options["launch"]
        launch = sample_launch(rng, S.palm_pos(d, idx), launch_cfg)
        self._place_object(launch.pos, launch.quat, launch.lin_vel, launch.ang_vel)
        self.last_launch = launch
        self.palm_z0 = float(S.palm_pos(d, idx)[2])
        self.target_quat = launch.quat.copy()
        return self._observation(), self._info(n_contacts=0, holding=False)

    def _place_object(self, pos, quat, lin_vel, ang_vel) -> None:
        """Set the object's free joint (world-frame velocities) and recompute derived quantities."""
        m, d, idx = self.model, self.data, self.idx
        d.qpos[idx.object_qpos: idx.object_qpos + 3] = pos
        d.qpos[idx.object_qpos + 3: idx.object_qpos + 7] = np.asarray(quat) / np.linalg.norm(quat)
        d.qvel[idx.object_dof: idx.object_dof + 3] = lin_vel
        mujoco.mj_forward(m, d)
        rot = d.xmat[idx.object_body].reshape(3, 3)
        d.qvel[idx.object_dof + 3: idx.object_dof + 6] = rot.T @ np.asarray(ang_vel)
        mujoco.mj_forward(m, d)

    def step(self, action):
        action = validate_action(action, self.n_actions)
        m, d, idx = self.model, self.data, self.idx
        d.ctrl[:] = to_ctrl(action, idx.ctrl_low, idx.ctrl_high)
        for _ in range(self.cfg.substeps):
            mujoco.mj_step(m, d)
        self.step_count += 1
        n_contacts, on_floor = S.contacts(d, idx)
        obj = S.object_pos(d, idx)
        dropped_now = not self.dropped and is_dropped(obj[2], self.palm_z0, on_floor, self.cfg.success)
        self.dropped = self.dropped or dropped_now
        distance = object_palm_distance(obj, S.palm_pos(d, idx))
        holding = is_holding(n_contacts, distance, self.cfg.success)
        self.hold_streak = update_hold_streak(self.hold_streak, holding)
        terms = self._reward_terms(action, dropped_now)
        reward = float(total_reward(terms, self.coeffs))
        terminated = self.dropped
        truncated = self.step_count >= self.cfg.episode_steps and not terminated
        info = self._info(n_contacts=n_contacts, holding=holding)
        info["reward_terms"] = {k: float(v) for k, v in weighted_terms(terms, self.coeffs).items()}
        return self._observation(), reward, terminated, truncated, info

    def _reward_terms(self, action: np.ndarray, dropped_now: bool) -> dict:
        m, d, idx = self.model, self.data, self.idx
        tip_lin, tip_ang = S.fingertip_vel(m, d, idx)
        return reward_terms(
            palm_pos=S.palm_pos(d, idx), object_pos=S.object_pos(d, idx), object_quat=S.object_quat(d, idx),
            target_quat=self.target_quat, fingertip_pos=S.fingertip_pos(d, idx), fingertip_lin_vel=tip_lin,
            fingertip_ang_vel=tip_ang, action=action[N_BASE:], torque=S.hand_actuator_force(d),
            joint_vel=S.hand_actuator_vel(d), dropped_this_step=dropped_now)

    def _observation(self) -> dict:
        d, idx = self.data, self.idx
        obs = {
            "agent_pos": np.concatenate([S.base_qpos(d, idx), S.hand_qpos(d, idx)]).astype(np.float32),
            "environment_state": self.environment_state().astype(np.float32),
        }
        if self.camera is not None:
            obs["point_cloud"] = self.camera.capture(self.model, d, self.np_random)
        return obs

    def environment_state(self) -> np.ndarray:
        d, idx = self.data, self.idx
        return np.concatenate([S.object_pos(d, idx), S.object_quat(d, idx), S.object_lin_vel(d, idx),
                               S.object_ang_vel(d, idx), S.palm_pos(d, idx), S.fingertip_pos(d, idx).ravel()])

    def _info(self, n_contacts: int, holding: bool) -> dict:
        d, idx = self.data, self.idx
        done = self.step_count >= self.cfg.episode_steps
        return {
            "is_success": is_success(self.hold_streak, self.dropped, self.step_count, self.cfg.episode_steps,
                                     self.cfg.success) if done else False,
            "dropped": self.dropped,
            "object_palm_distance": object_palm_distance(S.object_pos(d, idx), S.palm_pos(d, idx)),
            "n_hand_contacts": n_contacts,
            "in_contact": n_contacts > 0,
            "holding": holding,
            "hold_streak": self.hold_streak,
            "step": self.step_count,
        }

    # ---- rendering
    def render(self):
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = make_renderer(self.model, self.cfg.render_height, self.cfg.render_width)
        self._renderer.update_scene(self.data, camera="front")
        return self._renderer.render().copy()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """An offscreen renderer, or a RuntimeError that says how to get one.

    MuJoCo picks its GL backend from ``MUJOCO_GL`` when it is first imported; this package sets
    ``MUJOCO_GL=egl`` by default (see ``__init__``) unless the user chose one.
    """
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as err:  # noqa: BLE001
        raise RuntimeError(
            f"offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: {err}. Install EGL "
            "(Debian: libegl1) or OSMesa (libosmesa6) and set MUJOCO_GL=egl or MUJOCO_GL=osmesa before mujoco "
            "is imported. Observations (including point clouds) do not need rendering; only render() does."
        ) from err
