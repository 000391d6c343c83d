"""The catching env with real MuJoCo: every hand x object, gymnasium's checker, determinism, the base,
rendering and bad input (unknown names, malformed meshes, malformed actions)."""
from __future__ import annotations

import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import trimesh
from gymnasium.utils.env_checker import check_env

import lerobot_env_telecatch
from lerobot_env_telecatch import ENV_ID, HAND_IDS
from lerobot_env_telecatch.actions import to_ctrl
from lerobot_env_telecatch.catch_env import ENV_STATE_DIM, ENV_STATE_NAMES, TelecatchEnv
from lerobot_env_telecatch.config import LAUNCH_MODES
from lerobot_env_telecatch.hands import hand_names
from lerobot_env_telecatch.objects import TRAIN_OBJECTS, UNSEEN_OBJECTS, object_names
from lerobot_env_telecatch.scene import BASE_JOINTS, N_BASE

N_POINTS = 1300
OBJECTS = TRAIN_OBJECTS + UNSEEN_OBJECTS
# (action dim = 6 base + hand actuators, agent_pos dim = 6 base + hand joints)
HAND_SIZES = {"shadow": (6 + 20, 6 + 24), "linker16": (6 + 16, 6 + 20), "linker20": (6 + 20, 6 + 20)}
# the point cloud is the costly part of an observation: on for one object per hand, off otherwise
CLOUD_OBJECT = {"shadow": "ball", "linker16": "teapot", "linker20": "bottle"}
INFO_TYPES = {"is_success": bool, "dropped": bool, "object_palm_distance": float, "n_hand_contacts": int,
              "in_contact": bool, "holding": bool, "hold_streak": int, "step": int}


def make(hand: str = "shadow", object: str = "ball", **kwargs) -> gym.Env:  # noqa: A002 (the env's kwarg)
    return gym.make(ENV_ID, hand=hand, object=object, **kwargs)


def assert_observation(obs: dict, env: gym.Env, n_state: int, cloud: bool) -> None:
    expected = {"agent_pos", "environment_state"} | ({"point_cloud"} if cloud else set())
    assert set(obs) == expected
    assert obs["agent_pos"].shape == (n_state,) and obs["agent_pos"].dtype == np.float32
    assert obs["environment_state"].shape == (ENV_STATE_DIM,) == (31,)
    assert obs["environment_state"].dtype == np.float32
    if cloud:
        assert obs["point_cloud"].shape == (N_POINTS, 3) and obs["point_cloud"].dtype == np.float32
    for key, value in obs.items():
        space = env.observation_space[key]
        assert value.shape == space.shape and value.dtype == space.dtype, key
        assert np.isfinite(value).all(), f"{key} has non-finite entries"
    assert env.observation_space.contains(obs)


def test_catalogue_and_registration():
    assert set(TRAIN_OBJECTS) == {"ball", "bear", "cookie", "cup", "fish", "ipod", "showerhead", "teapot",
                                  "truck", "vase"}
    assert set(UNSEEN_OBJECTS) == {"eraser", "telephone", "bottle"}
    assert {"shadow", "linker16", "linker20"} <= set(hand_names())
    assert ENV_ID == "lerobot_env_telecatch/Catch-v0" and ENV_ID in gym.registry
    assert lerobot_env_telecatch.__version__
    for hand, env_id in HAND_IDS.items():
        env = gym.make(env_id, object="cookie", point_cloud=False)
        assert env.unwrapped.cfg.hand == hand and env.unwrapped.cfg.object == "cookie"
        assert env.action_space.shape == (HAND_SIZES[hand][0],)
        env.close()


@pytest.mark.parametrize("obj", OBJECTS)
@pytest.mark.parametrize("hand", sorted(HAND_SIZES))
def test_every_hand_and_object_resets_and_steps_finitely(hand, obj):
    cloud = CLOUD_OBJECT[hand] == obj
    n_action, n_state = HAND_SIZES[hand]
    env = make(hand, obj, point_cloud=cloud, render_mode=None)
    try:
        assert env.action_space.shape == (n_action,) and env.action_space.dtype == np.float32
        assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
        assert len(env.unwrapped.action_names) == n_action and len(env.unwrapped.state_names) == n_state
        obs, info = env.reset(seed=3)
        assert_observation(obs, env, n_state, cloud)
        assert info["step"] == 0 and not info["dropped"] and not info["is_success"]
        env.action_space.seed(3)
        for step in range(1, 5):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert_observation(obs, env, n_state, cloud)
            assert isinstance(reward, float) and np.isfinite(reward)
            assert isinstance(terminated, bool) and isinstance(truncated, bool)
            for key, kind in INFO_TYPES.items():
                assert isinstance(info[key], kind), (key, type(info[key]))
            assert info["step"] == step and np.isfinite(info["object_palm_distance"])
            assert all(np.isfinite(v) for v in info["reward_terms"].values())
            data = env.unwrapped.data
            assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
            if terminated:
                break
    finally:
        env.close()


def test_environment_state_layout_matches_the_simulation():
    from lerobot_env_telecatch import sim_state as S

    assert len(ENV_STATE_NAMES) == ENV_STATE_DIM == 31
    env = make("linker16", "cup", point_cloud=False, render_mode=None)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.zeros(env.action_space.shape))
    u = env.unwrapped
    expected = np.concatenate([S.object_pos(u.data, u.idx), S.object_quat(u.data, u.idx),
                               S.object_lin_vel(u.data, u.idx), S.object_ang_vel(u.data, u.idx),
                               S.palm_pos(u.data, u.idx), u.data.site_xpos[u.idx.fingertip_sites].ravel()])
    np.testing.assert_allclose(obs["environment_state"], expected, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(obs["agent_pos"][:N_BASE], u.data.qpos[u.idx.base_qpos], atol=1e-6)
    env.close()


def test_gymnasium_check_env_passes():
    env = make("shadow", "ball")  # point cloud on, rgb_array rendering
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # unbounded observation Boxes (positions, velocities) are normal for MuJoCo envs: the only advice allowed
    advice = ("observation space minimum value is -infinity", "observation space maximum value is infinity")
    checker = [str(w.message) for w in caught if "WARN" in str(w.message)]  # gymnasium's logger.warn
    other = [m for m in checker if not any(a in m for a in advice)]
    assert not other, other
    env.close()


def _episode(env: gym.Env, seed: int, actions: np.ndarray) -> list:
    obs, info = env.reset(seed=seed)
    trace = [(obs, None, None, None, info)]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            break
    return trace


def _assert_same(a: list, b: list) -> None:
    assert len(a) == len(b)
    for (obs_a, *rest_a), (obs_b, *rest_b) in zip(a, b):
        assert set(obs_a) == set(obs_b)
        for key in obs_a:
            assert np.array_equal(obs_a[key], obs_b[key]), key
        assert rest_a == rest_b  # reward, terminated, truncated, info (incl. reward_terms), exactly


def test_same_seed_same_episode_and_different_seeds_differ():
    env_a, env_b = make("shadow", "teapot"), make("shadow", "teapot")  # point cloud + randomisation on
    actions = np.random.default_rng(0).uniform(-1, 1, size=(50, env_a.action_space.shape[0]))
    first = _episode(env_a, 11, actions)
    assert len(first) > 10 and "point_cloud" in first[0][0]
    _assert_same(first, _episode(env_b, 11, actions))   # a second instance
    _assert_same(first, _episode(env_a, 11, actions))   # the same instance after an episode (params restored)
    other = _episode(env_b, 12, actions)
    assert not np.array_equal(first[0][0]["environment_state"], other[0][0]["environment_state"])
    assert not np.array_equal(first[0][0]["point_cloud"], other[0][0]["point_cloud"])
    assert [r for _, r, *_ in first[1:6]] != [r for _, r, *_ in other[1:6]]
    env_a.close()
    env_b.close()


def test_episode_length_and_truncation():
    env = make("linker20", "ball", episode_steps=12, point_cloud=False, render_mode=None)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    u = env.unwrapped
    for step in range(1, 13):
        # keep the object hovering above the palm so that the episode cannot end by a drop
        palm = u.data.site_xpos[u.idx.palm_site]
        u._place_object(palm + [0.0, 0.0, 0.15], [1, 0, 0, 0], np.zeros(3), np.zeros(3))
        _, _, terminated, truncated, info = env.step(zero)
        assert not terminated and truncated == (step == 12)
        if step < 12:
            assert info["is_success"] is False  # success is only decided at the end
    assert u._max_episode_steps == 12 and u.cfg.control_hz == 60
    env.close()


# ---- the moving base (position-controlled translation + rotation)

def _base_run(hand: str, base_action: np.ndarray, steps: int = 40):
    """Hold the object out of the way and command the base; returns (env, base qvel over the last steps,
    base actuator forces over the last steps)."""
    env = make(hand, "ball", point_cloud=False, randomize=False, launch_mode="drop", render_mode=None)
    env.reset(seed=0)
    u = env.unwrapped
    action = np.zeros(env.action_space.shape)
    action[:N_BASE] = base_action
    qvel, force = [], []
    for step in range(steps):
        u._place_object([0.6, 0.6, 0.3], [1, 0, 0, 0], np.zeros(3), np.zeros(3))  # far from the hand
        for _ in range(u.cfg.substeps):  # the same physics as env.step, read at every substep
            u.data.ctrl[:] = to_ctrl(action, u.idx.ctrl_low, u.idx.ctrl_high)
            mujoco.mj_step(u.model, u.data)
            if step >= steps - 10:
                qvel.append(u.data.qvel[u.idx.base_dof].copy())
                force.append(u.data.actuator_force[:N_BASE].copy())
    return env, np.array(qvel), np.array(force)


@pytest.mark.parametrize("hand", ["shadow", "linker16"])
def test_base_joint_ranges_are_the_documented_radians_and_metres(hand):
    """scene.BASE_JOINTS gives ranges in m / rad; an MjSpec compiles angles as degrees unless told otherwise."""
    env = make(hand, "ball", point_cloud=False, render_mode=None)
    model, idx = env.unwrapped.model, env.unwrapped.idx
    for i, (name, _, _, rng, *_) in enumerate(BASE_JOINTS):
        joint = model.joint(name)
        np.testing.assert_allclose(model.jnt_range[joint.id], rng, err_msg=f"{name} joint range")
        np.testing.assert_allclose(model.actuator_ctrlrange[i], rng, err_msg=f"{name} ctrlrange")
    assert idx.base_qpos.shape == (N_BASE,)
    env.close()


@pytest.mark.parametrize("hand", ["shadow", "linker16"])
def test_base_rests_under_a_constant_action(hand):
    """Zero action: the base servos hold the mid pose without chattering against their force limits."""
    env, qvel, force = _base_run(hand, np.zeros(N_BASE))
    assert np.abs(qvel).max() < 0.05, f"base joint speeds at rest up to {np.abs(qvel).max(axis=0)} (m/s, rad/s)"
    limits = np.array([b[6] for b in BASE_JOINTS])
    assert (np.abs(force) < 0.5 * limits).all(), f"base forces at rest up to {np.abs(force).max(axis=0)}"
    env.close()


@pytest.mark.parametrize("hand", ["shadow", "linker16"])
def test_base_tracks_its_position_targets(hand):
    target_action = np.array([0.5, -0.5, 0.5, 0.5, 0.5, -0.5])
    env, _, _ = _base_run(hand, target_action, steps=45)
    u = env.unwrapped
    target = to_ctrl(target_action, u.idx.ctrl_low[:N_BASE], u.idx.ctrl_high[:N_BASE])
    np.testing.assert_allclose(u.data.qpos[u.idx.base_qpos], target, atol=0.01,
                               err_msg="base (x, y, z, roll, pitch, yaw) did not reach its targets")
    env.close()


def test_render_returns_an_rgb_frame():
    env = make("shadow", "vase", point_cloud=False)
    env.reset(seed=0)
    frame = env.render()
    cfg = env.unwrapped.cfg
    assert frame.shape == (cfg.render_height, cfg.render_width, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image
    env.close()
    assert make("shadow", "vase", point_cloud=False, render_mode=None).unwrapped.render() is None


# ---- bad input

@pytest.mark.parametrize("factory", [lambda **kw: TelecatchEnv(**kw), lambda **kw: make(**kw)],
                         ids=["class", "gym.make"])
def test_unknown_hand_and_object_names_list_the_accepted_ones(factory):
    with pytest.raises(ValueError) as err:
        factory(hand="robotiq", object="ball")
    message = str(err.value)
    assert "robotiq" in message and all(name in message for name in hand_names())
    with pytest.raises(ValueError) as err:
        factory(hand="shadow", object="banana")
    message = str(err.value)
    assert "banana" in message and all(name in message for name in object_names())
    assert ".obj" in message and ".stl" in message


def test_bad_launch_and_render_modes():
    with pytest.raises(ValueError) as err:
        TelecatchEnv(launch_mode="catapult", point_cloud=False)
    assert "catapult" in str(err.value) and all(mode in str(err.value) for mode in LAUNCH_MODES)
    with pytest.raises(ValueError, match="rgb_array"):
        TelecatchEnv(render_mode="human", point_cloud=False)


def _write(path, text: str):
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("case", ["missing", "garbage", "flat", "nan", "few_faces"])
def test_malformed_mesh_files_raise_naming_the_file(tmp_path, case):
    path = {
        "missing": lambda: str(tmp_path / "missing.obj"),
        "garbage": lambda: _write(tmp_path / "garbage.obj", "this is not a mesh\nv 1 2\nf x y z\n"),
        "flat": lambda: _write(tmp_path / "flat.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv .5 .5 0\n"
                               "f 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\n"),
        "nan": lambda: _write(tmp_path / "nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                              "f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"),
        "few_faces": lambda: _write(tmp_path / "tri.stl", "solid t\nfacet normal 0 0 1\nouter loop\n"
                                    "vertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n"),
    }[case]()
    with pytest.raises(ValueError) as err:
        TelecatchEnv(object=path, point_cloud=False, render_mode=None)
    assert path in str(err.value) or path.split("/")[-1] in str(err.value)


def test_a_user_mesh_file_becomes_a_catchable_object(tmp_path):
    path = tmp_path / "brick.stl"
    trimesh.creation.box(extents=(0.08, 0.05, 0.03)).export(path)
    env = TelecatchEnv(hand="linker16", object=str(path), point_cloud=True, render_mode=None)
    obs, _ = env.reset(seed=0)
    assert_observation(obs, env, HAND_SIZES["linker16"][1], cloud=True)
    for _ in range(3):
        obs, reward, *_ = env.step(np.zeros(env.n_actions))
    assert np.isfinite(reward) and env.idx.obj.split == "user"
    env.close()


def _sim_snapshot(env: TelecatchEnv) -> dict:
    d = env.data
    return {"qpos": d.qpos.copy(), "qvel": d.qvel.copy(), "ctrl": d.ctrl.copy(), "act": d.act.copy(),
            "qacc_warmstart": d.qacc_warmstart.copy(), "time": d.time, "step_count": env.step_count,
            "hold_streak": env.hold_streak, "dropped": env.dropped,
            "rng": env.np_random.bit_generator.state}


def _assert_snapshot_equal(a: dict, b: dict) -> None:
    for key in a:
        if isinstance(a[key], np.ndarray):
            assert np.array_equal(a[key], b[key]), key
        else:
            assert a[key] == b[key], key


NAN_AT_3 = np.zeros(26)
NAN_AT_3[3] = np.nan
INF_AT_7 = np.zeros(26)
INF_AT_7[7] = np.inf
NEG_INF_AT_0 = np.zeros(26)
NEG_INF_AT_0[0] = -np.inf


@pytest.mark.parametrize("action, words", [
    (np.zeros(25), ["shape", "(25,)", "(26,)"]),
    (np.zeros((26, 1)), ["shape", "(26,)"]),
    (np.zeros((2, 26)), ["shape", "(26,)"]),
    (0.0, ["shape", "(26,)"]),
    ([], ["shape", "(26,)"]),
    (NAN_AT_3, ["NaN", "[3]"]),
    (INF_AT_7, ["inf", "[7]"]),
    (NEG_INF_AT_0, ["inf", "[0]"]),
    ("open the hand", ["numeric"]),
    ({"a": 1}, ["(26,)"]),
], ids=["short", "column", "batched", "scalar", "empty", "nan", "inf", "-inf", "string", "dict"])
def test_malformed_actions_are_rejected_and_leave_the_simulation_untouched(action, words):
    env = TelecatchEnv(hand="shadow", object="ball", point_cloud=False, render_mode=None)
    twin = TelecatchEnv(hand="shadow", object="ball", point_cloud=False, render_mode=None)
    env.reset(seed=5)
    twin.reset(seed=5)
    good = np.full(26, 0.25)
    env.step(good)
    twin.step(good)
    before = _sim_snapshot(env)
    with pytest.raises(ValueError) as err:
        env.step(action)
    for word in words:
        assert word in str(err.value), (word, str(err.value))
    _assert_snapshot_equal(before, _sim_snapshot(env))
    # and the rejected call left no trace: the next valid step equals a twin's that never saw it
    obs, reward, *_ = env.step(good)
    obs_twin, reward_twin, *_ = twin.step(good)
    assert reward == reward_twin
    assert all(np.array_equal(obs[k], obs_twin[k]) for k in obs)
    env.close()
    twin.close()


def test_randomised_object_falls_at_g():
    """Mass randomisation must not change free-fall acceleration (derived constants are refreshed)."""
    import mujoco

    env = TelecatchEnv(hand="shadow", object="ball", point_cloud=False, render_mode=None)
    for seed in range(5):
        env.reset(seed=seed)
        dof = env.idx.object_dof + 2
        v0 = env.data.qvel[dof]
        mujoco.mj_step(env.model, env.data)
        accel = (env.data.qvel[dof] - v0) / env.model.opt.timestep
        assert abs(accel + 9.81) < 1e-6, (seed, accel, env.episode_params)
