"""The stored form of the cloud (``core.dataset_schema``): float32 metres on a 2^-10 m grid, within 0.49 mm
of the env's cloud, on real env clouds and at the farthest points the depth camera can see; read back by
LeRobot as stored; stats in metres; a non-finite cloud refused by name."""
from __future__ import annotations

import json

import numpy as np
import pytest

from lerobot_telecatch.core.dataset_schema import (
    CLOUD_GRID_M,
    dataset_features,
    make_frame,
    matches_schema,
    store_cloud,
)

MM = 1e-3


def _real_clouds(n_frames: int = 40) -> np.ndarray:
    """(n_frames, 1300, 3) clouds of the real env (random actions, two objects, the paper's launches)."""
    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_env_telecatch.objects import get_object

    clouds, rng = [], np.random.default_rng(0)
    for name in ("ball", "teapot"):
        env = TelecatchEnv(hand="shadow", object=get_object(name), render_mode=None)
        obs, _ = env.reset(seed=1)
        for _ in range(n_frames // 2):
            clouds.append(obs["point_cloud"])
            obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.n_actions).astype(np.float32))
            if terminated or truncated:
                obs, _ = env.reset(seed=int(rng.integers(1 << 30)))
        env.close()
    return np.stack(clouds)


def _camera_far_corners() -> np.ndarray:
    """(4, 3) world points at the camera's maximum depth through the four image corners: the farthest
    points the camera can return (every returned point lies inside this frustum)."""
    from lerobot_env_telecatch.point_cloud import CameraConfig, camera_frame

    cfg = CameraConfig()
    axes = camera_frame(cfg)  # columns: right, up, backward
    tan_y = np.tan(np.deg2rad(cfg.fovy_deg) / 2)
    tan_x = tan_y * cfg.width / cfg.height
    dirs = np.array([[sx * tan_x, sy * tan_y, -1.0] for sx in (-1, 1) for sy in (-1, 1)])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return np.asarray(cfg.pos) + cfg.max_depth * dirs @ axes.T


def test_grid_cloud_within_half_a_millimetre_on_real_clouds_and_the_camera_extremes():
    clouds = _real_clouds()
    assert clouds.dtype == np.float32 and clouds.shape[1:] == (1300, 3)
    corners = _camera_far_corners()
    far = np.array([[-2 ** 13 + 0.3, 2 ** 13 - 0.3, 1e-9]], np.float32)  # float32's exact range of the grid
    for cloud in (*clouds, corners.astype(np.float32), far):
        stored = store_cloud(cloud)
        assert stored.dtype == np.float32
        err = np.abs(stored.astype(np.float64) - cloud.astype(np.float64))
        assert err.max() <= CLOUD_GRID_M / 2 <= 0.5 * MM, err.max()
        steps = stored.astype(np.float64) / CLOUD_GRID_M
        np.testing.assert_array_equal(steps, np.round(steps))  # exactly on the grid
        np.testing.assert_array_equal(store_cloud(stored), stored)  # idempotent
    assert CLOUD_GRID_M == 2.0 ** -10


def test_non_finite_cloud_is_refused_by_name_and_raw_form_kept_on_request():
    with pytest.raises(ValueError, match=r"observation\.point_cloud.*non-finite"):
        store_cloud(np.array([[np.nan, 0.0, 0.0]], np.float32))
    with pytest.raises(ValueError, match=r"observation\.point_cloud.*non-finite"):
        store_cloud(np.array([[0.0, np.inf, 0.0]], np.float32))
    raw = np.array([[0.1234567, -1.0, 2.5]], np.float32)
    np.testing.assert_array_equal(store_cloud(raw, grid_m=None), raw)
    assert store_cloud(raw)[0, 0] == 126 / 1024  # 0.1234567 m -> 126.42 steps -> 126


def test_matches_schema_only_for_its_features():
    names = [f"q{i}" for i in range(5)]
    defaults = {k: {"dtype": "int64", "shape": (1,), "names": None}
                for k in ("frame_index", "episode_index", "index", "task_index")}
    defaults["timestamp"] = {"dtype": "float32", "shape": (1,), "names": None}
    ours = {**dataset_features(names, names[:3], n_points=50), **defaults}
    assert matches_schema(ours)
    assert matches_schema({**dataset_features([f"s{i}" for i in range(30)], names), **defaults})
    assert not matches_schema({**ours, "observation.extra": {"dtype": "float32", "shape": (2,), "names": None}})
    assert not matches_schema({k: v for k, v in ours.items() if k != "next.reward"})
    assert not matches_schema({**ours, "action": {**ours["action"], "dtype": "float64"}})
    cloud = ours["observation.point_cloud"]
    assert not matches_schema({**ours, "observation.point_cloud": {**cloud, "dtype": "float16"}})
    assert not matches_schema({**ours, "observation.point_cloud": {**cloud, "shape": (50, 4)}})
    assert not matches_schema({"observation.state": {"dtype": "float32", "shape": (400,), "names": None}})


def test_lerobot_reads_the_stored_cloud_and_writes_metre_stats(tmp_path):
    """A LeRobot dataset of real clouds on the grid: LeRobot's own reader gives float32 equal to the stored
    values; stats.json equals the statistics of the stored values in metres (computed here with numpy,
    independently of LeRobot) and is within 0.5 mm of the env clouds'."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_telecatch.policies import fast_dataset

    clouds = _real_clouds(24)
    features = dataset_features([f"q{i}" for i in range(30)], [f"a{i}" for i in range(26)])
    ds = LeRobotDataset.create("test/schema", fps=60, features=features, root=tmp_path / "ds", use_videos=False)
    rng = np.random.default_rng(0)
    for ep in range(2):
        for t in range(12):
            obs = {"agent_pos": rng.normal(size=30), "environment_state": rng.normal(size=31),
                   "point_cloud": clouds[ep * 12 + t]}
            ds.add_frame(make_frame(obs, rng.uniform(-1, 1, 26), 0.0, False, t == 11, 0, "catch"))
        ds.save_episode()
    ds.finalize()
    read = LeRobotDataset("test/schema", root=tmp_path / "ds")
    assert read.meta.features["observation.point_cloud"]["dtype"] == "float32"
    for i in (0, 5, 12, 23):
        item = fast_dataset.original_get_item(read.reader, i)["observation.point_cloud"]
        assert str(item.dtype) == "torch.float32"
        np.testing.assert_array_equal(item.numpy(), store_cloud(clouds[i]))
    stats = json.loads((tmp_path / "ds" / "meta" / "stats.json").read_text())["observation.point_cloud"]
    stored = np.stack([store_cloud(c) for c in clouds]).astype(np.float64).reshape(-1, 3)
    np.testing.assert_allclose(stats["mean"], stored.mean(0), atol=1e-6)
    # (LeRobot's std is sqrt(E[x^2] - E[x]^2) in float32: a few micrometres of cancellation)
    np.testing.assert_allclose(stats["std"], stored.std(0), atol=2e-5)
    np.testing.assert_array_equal(np.asarray(stats["min"]), stored.min(0))
    np.testing.assert_array_equal(np.asarray(stats["max"]), stored.max(0))
    exact = clouds.astype(np.float64).reshape(-1, 3)
    for key, fn in (("mean", np.mean), ("min", np.min), ("max", np.max), ("std", np.std)):
        assert np.abs(np.asarray(stats[key]) - fn(exact, axis=0)).max() <= 0.5 * MM, key
