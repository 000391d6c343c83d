"""Where the fast dataset reader applies (``policies/fast_dataset.py``): items equal to LeRobot's own on
the Tele-Catch schema, cloud on the storage grid or not; LeRobot's path for a dataset with other features,
for another LeRobot version (one warning) and when switched off. (Equality on a real rolled-out dataset:
tests/test_policies.py.)"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

import lerobot_telecatch.plugins  # noqa: F401  (installs the fast reader, as every lerobot-* CLI does)
from lerobot.datasets.dataset_reader import DatasetReader
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot_telecatch.core import lerobot_version
from lerobot_telecatch.core.dataset_schema import dataset_features, make_frame
from lerobot_telecatch.policies import fast_dataset
from policy_fixtures import assert_items_equal

DELTAS = {"observation.point_cloud": [-1 / 60, 0.0], "observation.state": [-1 / 60, 0.0],
          "action": [i / 60 for i in range(4)]}
N_POINTS = 300


def _write(root, on_grid=True, extra_feature=False, lengths=(7, 5, 9)):
    """Our schema; ``on_grid=False``: the cloud as datasets written before the storage grid held it."""
    features = dataset_features([f"q{i}" for i in range(6)], [f"a{i}" for i in range(4)], n_points=N_POINTS)
    if extra_feature:
        features["observation.extra"] = {"dtype": "float32", "shape": (2,), "names": None}
    ds = LeRobotDataset.create("test/fast-reader", fps=60, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for ep, n in enumerate(lengths):
        for t in range(n):
            obs = {"agent_pos": rng.normal(size=6), "environment_state": rng.normal(size=31),
                   "point_cloud": rng.uniform(-1.5, 1.5, (N_POINTS, 3)).astype(np.float32)}
            frame = make_frame(obs, rng.uniform(-1, 1, 4), float(t), t == n - 1, t == n - 1, ep % 2,
                               f"task {ep % 2}")
            if not on_grid:
                frame["observation.point_cloud"] = obs["point_cloud"]
            if extra_feature:
                frame["observation.extra"] = rng.normal(size=2).astype(np.float32)
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()
    return root


@pytest.mark.parametrize("on_grid", [True, False])
@pytest.mark.parametrize("deltas", [None, DELTAS])
@pytest.mark.parametrize("episodes", [None, [0, 2]])
def test_items_equal_lerobots(tmp_path, on_grid, deltas, episodes):
    root = _write(tmp_path / "ds", on_grid)
    ds = LeRobotDataset("test/fast-reader", root=root, delta_timestamps=deltas, episodes=episodes)
    assert fast_dataset.is_installed()
    for i in range(len(ds)):
        fast, ref = ds[i], fast_dataset.original_get_item(ds.reader, i)
        assert_items_equal(fast, ref)
    assert fast_dataset._STATES.get(ds.reader) is not None  # the fast path was taken


def test_dataset_with_other_features_reads_through_lerobot(tmp_path, monkeypatch):
    root = _write(tmp_path / "ds", extra_feature=True)
    calls = []
    monkeypatch.setattr(fast_dataset, "fast_get_item", lambda *a: calls.append(a))
    ds = LeRobotDataset("test/fast-reader", root=root, delta_timestamps=DELTAS)
    item = ds[3]
    assert calls == [] and fast_dataset._STATES.get(ds.reader, "absent") is None
    assert item["observation.extra"].shape == (2,) and item["observation.point_cloud"].shape == (2, N_POINTS, 3)


@pytest.fixture
def reader_uninstalled():
    """The fast reader removed for the test and put back afterwards (as the plugin import left it); request
    it before ``monkeypatch`` so that it is put back after monkeypatch has undone its changes."""
    fast_dataset.uninstall()
    yield
    fast_dataset.install()
    assert fast_dataset.is_installed()


def test_other_lerobot_version_keeps_lerobots_reader_with_one_warning(reader_uninstalled, tmp_path, monkeypatch):
    monkeypatch.setattr(lerobot_version, "installed_lerobot_version", lambda: "0.7.0")
    monkeypatch.setattr(lerobot_version, "_warned", set())
    original = DatasetReader.get_item
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert fast_dataset.install() is False
        assert fast_dataset.install() is False
    relevant = [w for w in caught if "fast dataset reader" in str(w.message)]
    assert len(relevant) == 1 and issubclass(relevant[0].category, RuntimeWarning)
    assert "0.6.1" in str(relevant[0].message) and "0.7.0" in str(relevant[0].message)
    assert DatasetReader.get_item is original and not fast_dataset.is_installed()
    ds = LeRobotDataset("test/fast-reader", root=_write(tmp_path / "ds"))
    ds[0]
    assert ds.reader not in fast_dataset._STATES


@pytest.mark.parametrize("value", ["0", "false", "OFF"])
def test_switch_off(reader_uninstalled, tmp_path, monkeypatch, value):
    monkeypatch.setenv(fast_dataset.ENV_FLAG, value)
    assert fast_dataset.ENV_FLAG == "LEROBOT_TELECATCH_FAST_READER"
    assert fast_dataset.install() is False and not fast_dataset.is_installed()  # nothing patched at import
    monkeypatch.delenv(fast_dataset.ENV_FLAG)
    assert fast_dataset.install() is True
    monkeypatch.setenv(fast_dataset.ENV_FLAG, value)  # set after the import: each new dataset obeys it
    ds = LeRobotDataset("test/fast-reader", root=_write(tmp_path / "ds"))
    ds[0]
    assert fast_dataset._STATES.get(ds.reader, "absent") is None
