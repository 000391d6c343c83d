"""The launch and episode-parameter samplers draw their uniforms in one ``Generator.random(n)`` call: the
values must equal, bit for bit, numpy's own per-draw calls in the documented order (so a seed keeps giving
the datasets and evaluation tables recorded with the per-call code)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from lerobot_env_telecatch.config import LaunchConfig, RandomizationConfig
from lerobot_env_telecatch.randomization import (
    GRAVITY,
    LANDING_CLEARANCE,
    Launch,
    _uniform,
    sample_episode_params,
    sample_launch,
)


def test_uniform_from_random_equals_numpy_uniform():
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    for low, high in [(0.0, 1.0), (-0.01, 0.01), (0.5, 1.5), (0.0, 2 * np.pi), (0.95, 1.05), (-3.0, 7.25)]:
        want = a.uniform(low, high, size=2000)
        got = [_uniform(u, low, high) for u in b.random(2000).tolist()]
        assert np.array_equal(want, np.array(got))


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    """Shoemake's uniform unit quaternion from three draws, sign fixed to w >= 0 (as first written)."""
    u1, u2, u3 = rng.random(3)  # numpy's sin / cos (the draws are under test, not the libm)
    q = np.array([np.sqrt(1 - u1) * np.sin(2 * np.pi * u2), np.sqrt(1 - u1) * np.cos(2 * np.pi * u2),
                  np.sqrt(u1) * np.sin(2 * np.pi * u3), np.sqrt(u1) * np.cos(2 * np.pi * u3)])
    return q if q[0] >= 0 else -q


def _sample_launch_per_call(rng: np.random.Generator, palm_pos: np.ndarray, cfg: LaunchConfig) -> Launch:
    """The reference: ``sample_launch`` with one numpy call per draw (any mode), as it was written first."""
    px, py, pz = np.asarray(palm_pos, dtype=float).tolist()
    radius = rng.uniform(*cfg.landing_radius)
    angle = rng.uniform(0, 2 * np.pi)
    landing = [px + radius * np.cos(angle), py + radius * np.sin(angle), pz + LANDING_CLEARANCE]
    height = rng.uniform(*cfg.height)
    fall_time = math.sqrt(2 * max(height - LANDING_CLEARANCE, 1e-3) / GRAVITY)
    if cfg.mode == "drop":
        direction = (0.0, 0.0)
        speed = 0.0
    elif cfg.mode == "throw_x":
        direction = (rng.choice([-1.0, 1.0]), 0.0)
        speed = rng.uniform(*cfg.speed)
    else:
        theta = rng.uniform(0, 2 * np.pi)
        direction = (np.cos(theta), np.sin(theta))
        speed = rng.uniform(*cfg.speed)
    vx, vy = speed * direction[0], speed * direction[1]  # horizontal launch velocity
    noise = rng.uniform(-cfg.position_noise, cfg.position_noise, size=3).tolist()
    start = [landing[0] - vx * fall_time + noise[0], landing[1] - vy * fall_time + noise[1], pz + height + noise[2]]
    ang_vel = rng.uniform(-cfg.spin, cfg.spin, size=3)
    return Launch(pos=np.array(start, dtype=float), quat=_random_quat(rng), lin_vel=np.array([vx, vy, 0.0], dtype=float),
                  ang_vel=ang_vel, landing=np.array(landing, dtype=float))


@pytest.mark.parametrize("mode", ["drop", "throw", "throw_x"])
def test_sample_launch_equals_one_call_per_draw(mode):
    cfg = LaunchConfig(mode=mode)
    palm = np.array([0.01, -0.02, 0.63])
    for seed in range(300):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        fast, ref = sample_launch(a, palm, cfg), _sample_launch_per_call(b, palm, cfg)
        for field in ("pos", "quat", "lin_vel", "ang_vel", "landing"):
            assert np.array_equal(getattr(fast, field), getattr(ref, field)), (seed, field)
        assert a.random() == b.random()  # the generators are left in the same state


def test_sample_episode_params_equals_one_call_per_draw():
    cfg = RandomizationConfig()
    for seed in range(300):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        p = sample_episode_params(a, cfg)
        want = [b.uniform(*cfg.object_mass_scale), b.uniform(*cfg.hand_mass_scale), b.uniform(*cfg.friction_scale),
                b.uniform(*cfg.object_scale)]
        assert [p.object_mass_scale, p.hand_mass_scale, p.friction_scale, p.object_scale] == want
        assert a.random() == b.random()


def test_free_body_rotation_is_mj_kinematics_xmat():
    import mujoco

    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_env_telecatch.placement import free_body_rotation

    rng = np.random.default_rng(0)
    for hand, obj in [("shadow", "teapot"), ("linker16", "ball"), ("linker16", "truck")]:
        env = TelecatchEnv(hand=hand, object=obj, point_cloud=False)
        env.reset(seed=1)
        m, d, idx = env.model, env.data, env.idx
        for _ in range(50):
            quat = rng.normal(size=4) * rng.uniform(0.5, 2.0)  # not normalised: mj_kinematics normalises
            d.qpos[idx.object_qpos + 3: idx.object_qpos + 7] = quat
            mujoco.mj_kinematics(m, d)
            assert np.array_equal(free_body_rotation(d.qpos[idx.object_qpos + 3: idx.object_qpos + 7]),
                                  d.xmat[idx.object_body].reshape(3, 3))


@pytest.mark.parametrize("hand,obj,mode", [("shadow", "teapot", "throw"), ("linker16", "ball", "drop"),
                                           ("linker16", "truck", "throw_x"), ("shadow", "cup", "throw")])
def test_reset_without_forward_gives_the_same_trajectory(hand, obj, mode):
    """reset computes only positions (no mj_forward): observations, rewards and infos of the episodes that
    follow equal those after a reset that also ran mj_forward, bit for bit."""
    import mujoco

    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_env_telecatch.config import CatchConfig

    cfg = CatchConfig(launch=LaunchConfig(mode=mode))
    envs = [TelecatchEnv(hand=hand, object=obj, config=cfg, point_cloud=True) for _ in range(2)]
    rng = np.random.default_rng(5)
    for episode in range(3):
        first = [env.reset(seed=40 + episode) for env in envs]
        mujoco.mj_forward(envs[1].model, envs[1].data)  # the reference: a full forward after the reset
        for key in first[0][0]:
            assert np.array_equal(first[0][0][key], first[1][0][key]), key
        for _ in range(envs[0].cfg.episode_steps):
            action = rng.uniform(-1, 1, envs[0].n_actions)
            (o0, r0, te0, tr0, i0), (o1, r1, te1, tr1, i1) = (env.step(action) for env in envs)
            for key in o0:
                assert np.array_equal(o0[key], o1[key]), key
            assert (r0, te0, tr0, i0["is_success"], i0["dropped"]) == (r1, te1, tr1, i1["is_success"], i1["dropped"])
            if te0 or tr0:
                break
