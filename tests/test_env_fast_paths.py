"""The env's fast paths give exactly what the straightforward code gives.

- depth camera: the culled cast (only rays inside the geoms' projected bounds) equals casting every
  ray, hit for hit; the default camera frames the catch region and sees >= 1300 hand/object points;
- step: observations, reward, reward terms, info and ctrl equal the pure functions / plain readers
  (``_observation_reference``, ``_reward_terms`` + ``total_reward``, ``sim_state.contacts``,
  ``to_ctrl``, ``object_palm_distance``), bit for bit;
- ``FusedReward`` equals ``total_reward`` / ``weighted_terms`` of ``reward_terms`` on random inputs;
- the cloud's resampling is seeded and does not shift the episodes of a seed.
"""
from __future__ import annotations

import itertools
from dataclasses import asdict, replace

import mujoco
import numpy as np
import pytest

from lerobot_env_telecatch import sim_state as S
from lerobot_env_telecatch.actions import to_ctrl
from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_env_telecatch.point_cloud import (CATCH_REGION, CameraConfig, DepthCamera, frame_region, project,
                                               resample)
from lerobot_env_telecatch.rewards import (FusedReward, RewardCoefficients, reward_terms, total_reward,
                                           weighted_terms)
from lerobot_env_telecatch.scene import N_BASE
from lerobot_env_telecatch.success import object_palm_distance


def _frames(env: TelecatchEnv, seed: int, n_steps: int, every: int, scale: float = 1.0):
    """Yield during random-action episodes (resets as they end), every ``every`` steps."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for t in range(n_steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(-scale, scale, env.n_actions))
        if t % every == 0:
            yield t
        if terminated or truncated:
            env.reset()


# ---------------------------------------------------------------- depth camera


@pytest.mark.parametrize("hand, obj", [("shadow", "teapot"), ("shadow", "cup"), ("linker16", "truck"),
                                       ("linker16", "fish"), ("linker20", "ball"), ("shadow", "eraser")])
def test_culled_cast_equals_casting_every_ray(hand, obj):
    env = TelecatchEnv(hand=hand, object=obj, point_cloud=False, render_mode=None)
    cam = DepthCamera(env.idx, 1300)
    n_frames = 0
    for _ in _frames(env, seed=3, n_steps=60, every=6, scale=1.2):
        points, geoms = cam.cast(env.model, env.data)
        n_cast = cam.last_n_cast
        points_all, geoms_all = cam.cast_all(env.model, env.data)
        assert np.array_equal(points, points_all) and np.array_equal(geoms, geoms_all)
        assert len(points) > 0 and n_cast < cam.n_rays / 4  # culling leaves a small share of the rays
        n_frames += 1
    assert n_frames >= 8


def test_culling_is_conservative_when_geoms_surround_the_camera():
    """A camera inside the hand: bounds that straddle or lie behind the image plane keep their rays."""
    env = TelecatchEnv(hand="shadow", object="cup", point_cloud=False, render_mode=None)
    env.reset(seed=0)
    palm = S.palm_pos(env.data, env.idx)
    for look in ([0.3, 0.0, 0.6], [-0.3, 0.05, 0.5], [0.0, 0.3, 0.9]):
        cfg = CameraConfig(pos=tuple(palm + [0.0, 0.0, 0.02]), look_at=tuple(look), fovy_deg=100.0, width=48, height=40)
        cam = DepthCamera(env.idx, 100, cfg)
        points, geoms = cam.cast(env.model, env.data)
        points_all, geoms_all = cam.cast_all(env.model, env.data)
        assert len(points_all) > 0
        assert np.array_equal(points, points_all) and np.array_equal(geoms, geoms_all)


def test_every_hit_lies_in_its_geoms_pixel_box():
    env = TelecatchEnv(hand="linker16", object="teapot", point_cloud=False, render_mode=None)
    cam = DepthCamera(env.idx, 1300)
    for _ in _frames(env, seed=1, n_steps=30, every=10):
        cam.cast_all(env.model, env.data)
        ray_geom = cam._geomid.copy()
        boxes = dict(zip(cam._geoms.tolist(), cam._pixel_boxes(env.model, env.data)))
        rows, cols = np.divmod(np.arange(cam.n_rays), cam.cfg.width)
        for g in np.unique(ray_geom[ray_geom >= 0]).tolist():
            c0, c1, r0, r1 = boxes[g]
            hit = ray_geom == g
            assert (cols[hit] >= c0).all() and (cols[hit] < c1).all()
            assert (rows[hit] >= r0).all() and (rows[hit] < r1).all()


def test_default_camera_frames_the_catch_region():
    cfg = CameraConfig()
    look, fovy, aspect = frame_region(cfg.pos)
    assert np.allclose(look, cfg.look_at, atol=2e-3)
    assert fovy <= cfg.fovy_deg <= fovy + 0.2
    assert abs(cfg.width / cfg.height - aspect) < 0.01
    corners = np.array(list(itertools.product(*zip(*CATCH_REGION))))
    px = project(cfg, corners)
    assert (px[:, 0] > -1.0).all() and (px[:, 0] < cfg.width).all()
    assert (px[:, 1] > -1.0).all() and (px[:, 1] < cfg.height).all()
    # and it is framed tightly: the region spans (almost) the whole image
    assert np.ptp(px[:, 0]) > 0.97 * cfg.width and np.ptp(px[:, 1]) > 0.97 * cfg.height


@pytest.mark.parametrize("hand", ["shadow", "linker16"])
def test_a_catch_episode_gives_a_dense_cloud(hand):
    """Typically >= 1300 of the rays hit the hand or the object (the cloud needs no padding)."""
    env = TelecatchEnv(hand=hand, object="ball", point_cloud=False, render_mode=None)
    cam = DepthCamera(env.idx, 1300)
    hits, cast = [], []
    for seed in (0, 1):
        env.reset(seed=seed)
        for t in range(env.cfg.episode_steps):
            _, _, terminated, truncated, _ = env.step(np.zeros(env.n_actions))
            if t % 3 == 0:
                _, geoms = cam.cast(env.model, env.data)
                hits.append(len(geoms))
                cast.append(cam.last_n_cast)
                assert env.idx.object_geom_mask[geoms].any()  # the object is in view
            if terminated or truncated:
                break
    assert np.median(hits) >= 1300
    assert np.median(cast) < 2.0 * np.median(hits)


def test_shadow_forearm_mesh_is_left_out_unless_asked_for():
    env = TelecatchEnv(hand="shadow", object="ball", point_cloud=False, render_mode=None)
    env.reset(seed=0)
    m = env.model
    forearm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hand/robot0:forearm")
    cam = DepthCamera(env.idx, 1300)
    _, geoms = cam.cast(m, env.data)
    assert cam.bodyexclude == forearm
    assert not (m.geom_bodyid[geoms] == forearm).any()
    with_meshes = DepthCamera(env.idx, 1300, replace(CameraConfig(), hand_meshes=True))
    points, geoms = with_meshes.cast(m, env.data)
    points_all, geoms_all = with_meshes.cast_all(m, env.data)
    assert np.array_equal(geoms, geoms_all) and np.array_equal(points, points_all)
    assert with_meshes.bodyexclude == 0 and (m.geom_bodyid[geoms] == forearm).sum() > 100


def test_resample_is_exact_size_seeded_and_keeps_every_hit_when_short():
    rng_points = np.random.default_rng(0).normal(size=(2000, 3))
    fallback = np.zeros(3, np.float32)
    a = resample(rng_points, 1300, np.random.default_rng(5), fallback)
    b = resample(rng_points, 1300, np.random.default_rng(5), fallback)
    assert a.shape == (1300, 3) and a.dtype == np.float32 and np.array_equal(a, b)
    assert len(np.unique(a, axis=0)) == 1300  # a subset without repeats
    few = rng_points[:500]
    c = resample(few, 1300, np.random.default_rng(5), fallback)
    assert c.shape == (1300, 3) and np.array_equal(np.unique(c, axis=0), np.unique(few.astype(np.float32), axis=0))
    assert np.array_equal(resample(few[:0], 7, np.random.default_rng(5), fallback), np.zeros((7, 3), np.float32))


def test_cloud_is_seeded_and_does_not_shift_the_episodes():
    """Same seed, same clouds; and the env with the cloud on runs the very episodes of the env without
    it (the cloud resamples from its own stream, spawned from the seed)."""
    envs = [TelecatchEnv(hand="linker16", object="bottle", point_cloud=cloud, render_mode=None)
            for cloud in (True, True, False)]
    outs = [[] for _ in envs]
    for env, out in zip(envs, outs):
        rng = np.random.default_rng(9)
        obs, _ = env.reset(seed=4)
        out.append(obs)
        for _ in range(70):  # several episodes, the later ones from seedless resets
            obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.n_actions))
            out.append((obs, reward, info))
            if terminated or truncated:
                obs, _ = env.reset()
                out.append(obs)
    for x, y, z in zip(*outs):
        ox, oy, oz = (v[0] if isinstance(v, tuple) else v for v in (x, y, z))
        assert np.array_equal(ox["point_cloud"], oy["point_cloud"])
        for k in oz:
            assert np.array_equal(ox[k], oz[k])
        if isinstance(x, tuple):
            assert x[1] == z[1] and x[2] == z[2]


# ---------------------------------------------------------------- step and reward


def _reference_step_outputs(env: TelecatchEnv, action: np.ndarray, dropped_now: bool):
    d, idx = env.data, env.idx
    terms = env._reward_terms(np.asarray(action, dtype=np.float64), dropped_now)
    weighted = {k: float(v) for k, v in weighted_terms(terms, env.coeffs).items()}
    return (env._observation_reference(), float(total_reward(terms, env.coeffs)), weighted,
            object_palm_distance(S.object_pos(d, idx), S.palm_pos(d, idx)), S.contacts(d, idx))


@pytest.mark.parametrize("hand, obj, dtype", [("shadow", "teapot", np.float64), ("linker16", "cup", np.float32),
                                              ("linker20", "cookie", np.float64)])
def test_step_equals_the_straightforward_computations(hand, obj, dtype):
    env = TelecatchEnv(hand=hand, object=obj, point_cloud=False, render_mode=None,
                       reward_coefficients=RewardCoefficients(rot=0.7, power=3e-3))
    rng = np.random.default_rng(7)
    env.reset(seed=11)
    saw_contact = saw_drop = False
    for _ in range(90):
        action = rng.uniform(-1.3, 1.3, env.n_actions).astype(dtype)  # some targets outside [-1, 1]
        was_dropped = env.dropped
        obs, reward, terminated, truncated, info = env.step(action)
        a64 = np.asarray(action, dtype=np.float64)
        assert np.array_equal(env.data.ctrl, to_ctrl(a64, env.idx.ctrl_low, env.idx.ctrl_high))
        dropped_now = env.dropped and not was_dropped
        ref_obs, ref_reward, ref_terms, ref_distance, (n_contacts, _) = _reference_step_outputs(env, a64, dropped_now)
        for k in ref_obs:
            assert obs[k].dtype == ref_obs[k].dtype and np.array_equal(obs[k], ref_obs[k]), k
        assert np.array_equal(env.environment_state(), np.concatenate(
            [S.object_pos(env.data, env.idx), S.object_quat(env.data, env.idx), S.object_lin_vel(env.data, env.idx),
             S.object_ang_vel(env.data, env.idx), S.palm_pos(env.data, env.idx),
             S.fingertip_pos(env.data, env.idx).ravel()]))
        assert type(reward) is float and reward == ref_reward
        assert info["reward_terms"] == ref_terms and list(info["reward_terms"]) == list(ref_terms)
        assert type(info["object_palm_distance"]) is float and info["object_palm_distance"] == ref_distance
        assert info["n_hand_contacts"] == n_contacts and info["in_contact"] == (n_contacts > 0)
        saw_contact |= n_contacts > 0
        saw_drop |= dropped_now
        if terminated or truncated:
            env.reset()
    assert saw_contact and saw_drop  # both branches were exercised


def _random_reward_inputs(rng: np.random.Generator, n_act: int) -> dict:
    scale = 10.0 ** rng.uniform(-4, 2)
    q = rng.normal(size=4)
    return dict(palm_pos=rng.normal(size=3) * scale, object_pos=rng.normal(size=3) * scale,
                object_quat=q / np.linalg.norm(q), target_quat=rng.normal(size=4),
                fingertip_pos=rng.normal(size=(5, 3)) * scale, fingertip_lin_vel=rng.normal(size=(5, 3)) * scale,
                fingertip_ang_vel=rng.normal(size=(5, 3)) * 10 * scale, action=rng.uniform(-1.5, 1.5, n_act),
                torque=rng.normal(size=n_act) * scale, joint_vel=rng.normal(size=n_act) * 3,
                dropped_this_step=bool(rng.random() < 0.3))


@pytest.mark.parametrize("n_act", [16, 20])
def test_fused_reward_equals_the_pure_functions(n_act):
    rng = np.random.default_rng(n_act)
    for coeffs in (RewardCoefficients(), RewardCoefficients(dist=3.3, ang=0.7, drop=0.5, act=1e-3)):
        fused = FusedReward(coeffs, n_act)
        for _ in range(400):
            kw = _random_reward_inputs(rng, n_act)
            terms = reward_terms(**kw)
            want = {k: float(v) for k, v in weighted_terms(terms, coeffs).items()}
            total, got = fused(**kw)
            assert got == want and list(got) == list(want)
            assert total == float(total_reward(terms, coeffs))
            lists = {k: (v.tolist() if isinstance(v, np.ndarray) and k not in ("action", "torque", "joint_vel") else v)
                     for k, v in kw.items()}
            assert fused.from_lists(*lists.values()) == (total, got)


def test_numpy_sums_short_rows_left_to_right():
    """``FusedReward`` relies on it: add.reduce over < 8 elements is ((a0 + a1) + a2) + ..."""
    rng = np.random.default_rng(0)
    for n in (3, 4, 5):
        for _ in range(2000):
            x = (rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8, size=n)).tolist()
            acc = x[0]
            for v in x[1:]:
                acc = acc + v
            assert np.add.reduce(np.array(x)) == acc


def test_coefficient_dict_is_cached_but_returned_as_a_fresh_copy():
    c = RewardCoefficients(lin=0.5)
    first = c.as_dict()
    assert first == asdict(c)
    first["lin"] = 99.0
    assert c.as_dict() == asdict(c)
