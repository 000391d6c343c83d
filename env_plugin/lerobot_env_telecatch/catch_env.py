"""``TelecatchEnv``: a dexterous hand on a moving base catches a launched object (gymnasium API)."""
from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np

from . import sim_state as S
from .actions import validate_action
from .config import CatchConfig, make_config
from .object_state import ENV_STATE_NAMES, ObjectTracker, env_state_names, observed_state
from .objects.base import ObjectModel
from .placement import place_object
from .point_cloud import CameraConfig, DepthCamera
from .randomization import (EpisodeParamWriter, NominalParams, noisy_joint_positions, refresh_derived_constants,
                            sample_episode_params, sample_launch)
from .rendering import make_renderer
from .rewards import FusedReward, RewardCoefficients, reward_terms
from .scene import N_BASE, build_scene
from .success import is_dropped, is_holding, is_success, update_hold_streak

ENV_STATE_DIM = len(ENV_STATE_NAMES)  # 31
_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])
_FLOAT64 = np.dtype(np.float64)  # the native float64 descriptor (a singleton)
_FLOAT32 = np.dtype(np.float32)
_PARKED = np.array([0.0, 0.0, -5.0])  # the object's position while reset locates the palm


class TelecatchEnv(gym.Env):
    """Catch a free-falling or thrown object with a palm-up dexterous hand.

    Observation (dict): ``agent_pos`` = base qpos (6) + hand joint qpos (J); ``environment_state`` =
    object pos/quat/lin-vel/ang-vel, palm pos, 5 fingertip positions (31, names in ENV_STATE_NAMES) with
    ``object_state="privileged"``; the tracker's object position and velocity and the palm and fingertips (24)
    with ``"tracked"``; the palm and fingertips (18) with ``"none"`` (``object_state.py``; names in
    ``env_state_names``); ``point_cloud`` = (n_points, 3) depth-camera points in the world frame (m).
    Action: normalised targets in [-1, 1] for the 6 base joints (x, y, z, roll, pitch, yaw) then
    every hand actuator; 0 = the middle of each actuator's range.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, hand: str = "shadow", object: str | ObjectModel = "ball", launch_mode: str | None = None,
                 episode_steps: int | None = None, point_cloud: bool | None = None, randomize: bool | None = None,
                 render_mode: str | None = "rgb_array", config: CatchConfig | None = None,
                 camera: CameraConfig = CameraConfig(), reward_coefficients: RewardCoefficients = RewardCoefficients(),
                 object_state: str | None = None):
        obj_model = object if isinstance(object, ObjectModel) else None
        obj_name = object.name if obj_model is not None else object
        self.cfg = make_config(hand, obj_name, launch_mode, episode_steps, point_cloud, randomize, config,
                               object_state)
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
            "environment_state": gym.spaces.Box(-np.inf, np.inf, shape=(len(self.env_state_names),),
                                                dtype=np.float32),
        }
        if self.cfg.point_cloud:
            spaces["point_cloud"] = gym.spaces.Box(-np.inf, np.inf, shape=(self.cfg.n_points, 3), dtype=np.float32)
        self.observation_space = gym.spaces.Dict(spaces)
        self._renderer = None
        self._max_episode_steps = self.cfg.episode_steps  # read by lerobot-eval through env.call
        self._cloud_rng = None     # the point cloud's resampling stream, spawned from np_random per seed
        self._cloud_parent = None  # the np_random it was spawned from
        # the object_state="tracked" estimate (object_state.py); its own stream, spawned after the cloud's
        self.tracker = (ObjectTracker(self.cfg.tracker, 1.0 / self.cfg.control_hz)
                        if self.cfg.object_state == "tracked" else None)
        self._setup_fast_paths()
        self._reset_state()

    def _setup_fast_paths(self) -> None:
        """Addresses and buffers for ``step``. ``_reward_terms`` and ``_observation_reference`` are the
        straightforward computations they reproduce exactly (tests/test_env_fast_paths.py)."""
        m, idx = self.model, self.idx
        self._fused_reward = FusedReward(self.coeffs, self.n_actions - N_BASE)
        self._write_episode_params = EpisodeParamWriter(m, self.nominal, idx).apply
        self._agent_qpos = S.contiguous_index(np.concatenate([idx.base_qpos, idx.hand_qpos]))  # a slice
        self._state_sites = np.concatenate([[idx.palm_site], idx.fingertip_sites]).astype(np.int64)
        self._state_site_flat = (3 * self._state_sites[:, None] + np.arange(3)).ravel()  # into site_xpos.ravel()
        self._contact_codes = S.contact_codes(m, idx).tolist()
        # the tip bodies' cvel rows as one flat take; the subtree centre of mass of their kinematic
        # tree (one root: the base every hand is mounted on) as one row
        tip_bodies = m.site_bodyid[idx.fingertip_sites]
        self._tip_cvel_flat = (6 * tip_bodies[:, None] + np.arange(6)).ravel()
        tip_roots = set(m.body_rootid[tip_bodies].tolist())
        if len(tip_roots) != 1:
            raise ValueError(f"hand {self.cfg.hand!r}: its fingertip sites lie in {len(tip_roots)} kinematic "
                             "trees; expected one (the base the scene mounts the hand on)")
        self._tip_root = tip_roots.pop()
        self._views_of = None  # the MjData the cached views below look into
        # reset: the nominal hand pose and the initial ctrl
        self._hand_qpos = S.contiguous_index(idx.hand_qpos)
        jr = m.jnt_range[idx.hand_joint_ids]
        self._q_low, self._q_high = jr[:, 0].copy(), jr[:, 1].copy()
        self._q_nominal = 0.5 * (jr[:, 0] + jr[:, 1])
        self._ctrl0 = 0.5 * (idx.ctrl_low + idx.ctrl_high)
        self._ctrl0[:N_BASE] = 0.0
        self._ctrl_low = idx.ctrl_low.copy()
        # to_ctrl's (a + 1) * 0.5 * (high - low) == (a + 1) * (0.5 * (high - low)): halving is exact
        self._ctrl_half_span = 0.5 * (idx.ctrl_high - idx.ctrl_low)
        self._ctrl = np.empty(self.n_actions)
        self._ones, self._minus_ones = np.ones(self.n_actions), np.full(self.n_actions, -1.0)
        self._substeps = self.cfg.substeps

    def _cache_views(self) -> None:
        """numpy views into ``self.data`` (MjData arrays never move; rebuilt if ``data`` is replaced)."""
        d, idx = self.data, self.idx
        oq, od = idx.object_qpos, idx.object_dof
        self._v_agent_qpos = d.qpos[self._agent_qpos] if isinstance(self._agent_qpos, slice) else None
        self._v_qpos = d.qpos
        self._v_obj_q = d.qpos[oq: oq + 7]
        self._v_obj_pos = d.qpos[oq: oq + 3]
        self._v_palm_pos = d.site_xpos[idx.palm_site]
        self._object_minus_palm = np.empty(3)
        self._v_obj_v = d.qvel[od: od + 3]
        self._v_obj_w = d.qvel[od + 3: od + 6]
        self._v_obj_rot = d.xmat[idx.object_body].reshape(3, 3)
        self._v_site_xpos_flat = _flat_view(d.site_xpos)
        self._v_cvel_flat = _flat_view(d.cvel)
        self._v_tip_com = d.subtree_com[self._tip_root]
        self._v_force = d.actuator_force[N_BASE:]
        self._v_vel = d.actuator_velocity[N_BASE:]
        self._v_ctrl = d.ctrl
        self._views_of = d

    @property
    def task_description(self) -> str:
        """Natural-language task (LeRobot's eval passes it to language-conditioned policies)."""
        return self.idx.obj.task

    @property
    def task(self) -> str:
        """The same text: LeRobot 0.6.1's eval probes every sub-env for ``task``, and a worker of an async
        vector env (``--eval.batch_size`` > 1) dies on a missing attribute."""
        return self.task_description

    # ---- names, for datasets and docs
    @property
    def state_names(self) -> list[str]:
        return list(self.idx.joint_names)

    @property
    def action_names(self) -> list[str]:
        return list(self.idx.actuator_names)

    @property
    def env_state_names(self) -> tuple[str, ...]:
        """Names of the ``environment_state`` observation in this env's ``object_state`` setting."""
        return env_state_names(self.cfg.object_state)

    def _reset_state(self) -> None:
        self.step_count = 0
        self.hold_streak = 0
        self.dropped = False
        self.palm_z0 = 0.0
        self.target_quat = _IDENTITY_QUAT.copy()
        self.last_launch = None
        self.episode_params = None

    # ---- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        if seed is not None or self._cloud_parent is not rng:
            self._cloud_rng = _spawn(rng)
            self._cloud_parent = rng
        self._reset_state()
        m, d, idx = self.model, self.data, self.idx
        self.episode_params = sample_episode_params(rng, self.cfg.randomization)
        self._write_episode_params(self.episode_params)
        refresh_derived_constants(m, d)
        mujoco.mj_resetData(m, d)
        d.ctrl[:] = self._ctrl0  # mid-range fingers, base at zero
        noise = self.cfg.randomization.joint_position_noise if self.cfg.randomization.enabled else 0.0
        d.qpos[self._hand_qpos] = noisy_joint_positions(rng, self._q_nominal, self._q_low, self._q_high, noise)
        d.qpos[idx.object_qpos: idx.object_qpos + 3] = _PARKED  # out of the way while the palm is located
        mujoco.mj_kinematics(m, d)  # positions only (a full mj_forward here would be overwritten below)
        launch_cfg = self.cfg.launch if not (options and "launch" in options) else options["launch"]
        launch = sample_launch(rng, S.palm_pos(d, idx), launch_cfg)
        self._place_object(launch.pos, launch.quat, launch.lin_vel, launch.ang_vel, positions_only=True)
        self.last_launch = launch
        self.palm_z0 = float(S.palm_pos(d, idx)[2])
        self.target_quat = launch.quat.copy()
        if self.tracker is not None:
            self.tracker.reset(_spawn(rng), launch.pos)  # spawned after the cloud's: neither shifts the other
        return self._observation(), self._info(n_contacts=0, holding=False)

    def _place_object(self, pos, quat, lin_vel, ang_vel, positions_only: bool = False) -> None:
        """``placement.place_object`` on this env's simulation."""
        place_object(self.model, self.data, self.idx, pos, quat, lin_vel, ang_vel, positions_only)

    def step(self, action):
        # The same numbers as the straightforward code (``validate_action``, ``to_ctrl``,
        # ``sim_state.contacts``, ``_observation_reference``, ``_reward_terms`` + ``total_reward``),
        # with few numpy calls: tests/test_env_fast_paths.py checks each one.
        a = self._checked_action(action)
        d = self.data
        if self._views_of is not d:
            self._cache_views()
        self._set_ctrl(a)
        mujoco.mj_step(self.model, d, self._substeps)
        self.step_count += 1
        n_contacts, on_floor = self._object_contacts()
        state = self._read_state()
        if self.tracker is not None:
            self.tracker.update(state[0:3])
        st = state.tolist()
        succ = self.cfg.success
        dropped_now = not self.dropped and is_dropped(st[2], self.palm_z0, on_floor, succ)
        self.dropped = self.dropped or dropped_now
        distance = self._object_palm_distance()
        holding = is_holding(n_contacts, distance, succ)
        self.hold_streak = update_hold_streak(self.hold_streak, holding)
        reward, weighted = self._step_reward(st, a, dropped_now)
        terminated = self.dropped
        truncated = self.step_count >= self.cfg.episode_steps and not terminated
        info = self._info(n_contacts=n_contacts, holding=holding, distance=distance)
        info["reward_terms"] = weighted
        return self._observation(state), reward, terminated, truncated, info

    def _checked_action(self, action) -> np.ndarray:
        """``validate_action(action)``, without its numpy calls for a finite float array of the right shape."""
        n = self.n_actions
        if type(action) is np.ndarray and action.shape == (n,) and action.dtype.kind == "f":
            a = action if action.dtype is _FLOAT64 else action.astype(np.float64)
            # a finite sum of squares has no NaN/inf in it (an overflow only takes the slow way)
            if math.isfinite(a.dot(a)):
                return a
        return validate_action(action, n)  # converts, or raises naming the bad entries

    def _set_ctrl(self, a: np.ndarray) -> None:
        """``d.ctrl = to_ctrl(a)``: low + (clip(a, -1, 1) + 1) * 0.5 * (high - low). The constants
        are arrays: numpy handles array operands faster than Python scalars."""
        c, ones = self._ctrl, self._ones
        np.maximum(a, self._minus_ones, c)
        np.minimum(c, ones, c)
        np.add(c, ones, c)
        np.multiply(c, self._ctrl_half_span, c)
        np.add(c, self._ctrl_low, self._v_ctrl)

    def _object_contacts(self) -> tuple[int, bool]:
        """``sim_state.contacts``: (hand-object contacts, whether the object touches the floor)."""
        d = self.data
        n_contacts, on_floor = 0, False
        if d.ncon:
            codes = self._contact_codes
            for g1, g2 in d.contact.geom.tolist():
                k = codes[g1] + codes[g2]
                if k == 3:    # S.CODE_OBJECT + S.CODE_HAND
                    n_contacts += 1
                elif k == 9:  # S.CODE_OBJECT + S.CODE_FLOOR
                    on_floor = True
        return n_contacts, on_floor

    def _step_reward(self, st: list, a: np.ndarray, dropped_now: bool) -> tuple[float, dict]:
        """(reward, weighted terms) of ``_reward_terms`` + ``total_reward``; ``st`` = the state as a list."""
        return self._fused_reward.from_tip_rows(
            st[13:16], st[0:3], st[3:7], self.target_quat.tolist(), st[16:31],
            self._v_cvel_flat.take(self._tip_cvel_flat).tolist(), self._v_tip_com.tolist(), a[N_BASE:],
            self._v_force, self._v_vel, dropped_now)

    def _reward_terms(self, action: np.ndarray, dropped_now: bool) -> dict:
        """The unweighted Eq. 3 terms of the current state by the pure functions (the reference that
        ``step``'s fused computation reproduces)."""
        m, d, idx = self.model, self.data, self.idx
        tip_lin, tip_ang = S.fingertip_vel(m, d, idx)
        return reward_terms(
            palm_pos=S.palm_pos(d, idx), object_pos=S.object_pos(d, idx), object_quat=S.object_quat(d, idx),
            target_quat=self.target_quat, fingertip_pos=S.fingertip_pos(d, idx), fingertip_lin_vel=tip_lin,
            fingertip_ang_vel=tip_ang, action=action[N_BASE:], torque=S.hand_actuator_force(d),
            joint_vel=S.hand_actuator_vel(d), dropped_this_step=dropped_now)

    def _read_state(self) -> np.ndarray:
        """``environment_state()`` (float64, 31): object pos, quat, linear and angular velocity (world),
        palm and fingertip positions."""
        if self._views_of is not self.data:
            self._cache_views()
        ang = self._v_obj_rot @ self._v_obj_w  # as sim_state.object_ang_vel
        sites = self._v_site_xpos_flat.take(self._state_site_flat)
        return np.concatenate((self._v_obj_q, self._v_obj_v, ang, sites))

    def _object_palm_distance(self) -> float:
        """``object_palm_distance(object_pos, palm_pos)``: np.linalg.norm of a vector is sqrt(x . x)."""
        if self._views_of is not self.data:
            self._cache_views()
        x = np.subtract(self._v_obj_pos, self._v_palm_pos, self._object_minus_palm)
        return math.sqrt(x.dot(x))

    def _observation(self, state: np.ndarray | None = None) -> dict:
        if state is None:
            state = self._read_state()
        agent = self._v_agent_qpos if self._v_agent_qpos is not None else self._v_qpos.take(self._agent_qpos)
        if self.cfg.object_state != "privileged":
            t = self.tracker
            state = observed_state(self.cfg.object_state, state, t and t.position, t and t.velocity)
        obs = {"agent_pos": agent.astype(_FLOAT32), "environment_state": state.astype(_FLOAT32)}
        if self.camera is not None:
            if self._cloud_rng is None:  # observed before the first reset
                self._cloud_rng, self._cloud_parent = _spawn(self.np_random), self.np_random
            obs["point_cloud"] = self.camera.capture(self.model, self.data, self._cloud_rng)
        return obs

    def _observation_reference(self) -> dict:
        """Agent and environment state by the straightforward readers (for tests; no point cloud)."""
        d, idx = self.data, self.idx
        env_state = np.concatenate([S.object_pos(d, idx), S.object_quat(d, idx), S.object_lin_vel(d, idx),
                                    S.object_ang_vel(d, idx), S.palm_pos(d, idx), S.fingertip_pos(d, idx).ravel()])
        return {"agent_pos": np.concatenate([S.base_qpos(d, idx), S.hand_qpos(d, idx)]).astype(np.float32),
                "environment_state": env_state.astype(np.float32)}

    def environment_state(self) -> np.ndarray:
        """The simulator's privileged state (31, ENV_STATE_NAMES) in every ``object_state`` setting."""
        return self._read_state()

    def _info(self, n_contacts: int, holding: bool, distance: float | None = None) -> dict:
        done = self.step_count >= self.cfg.episode_steps
        if distance is None:
            distance = self._object_palm_distance()
        return {
            "is_success": is_success(self.hold_streak, self.dropped, self.step_count, self.cfg.episode_steps,
                                     self.cfg.success) if done else False,
            "dropped": self.dropped,
            "object_palm_distance": distance,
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


def _flat_view(a: np.ndarray) -> np.ndarray:
    """``a`` as a 1-D view into the same memory (a copy would go stale)."""
    flat = a.reshape(-1)
    if not np.shares_memory(flat, a):
        raise RuntimeError("expected a contiguous MjData array")
    return flat


def _spawn(rng: np.random.Generator) -> np.random.Generator:
    """An independent stream derived from ``rng``'s seed without drawing from it, so the point cloud
    never shifts the episodes (launches, randomisation) of a seed."""
    try:
        return rng.spawn(1)[0]
    except (TypeError, ValueError, AttributeError):  # a bit generator without a SeedSequence
        return rng
