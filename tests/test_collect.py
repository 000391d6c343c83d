"""``telecatch collect``: a real collection read back with LeRobot and checked frame by frame against the env.

Tiny runs: 2 objects x 3 episodes of 16 steps, a random-weight (but real, rsl-rl exported) expert.
"""
from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import torch

from test_collect_support import EPISODE_STEPS, TEST_OBJECTS, make_tiny_expert

REPO = "test/telecatch-collect"
DT = 1.0 / 60


@pytest.fixture(scope="module")
def expert_dir(tmp_path_factory) -> Path:
    return make_tiny_expert(tmp_path_factory.mktemp("expert") / "expert")


def _cfg(root: Path, expert: Path, **kw):
    from lerobot_telecatch.expert.collect import CollectConfig

    base = dict(root=str(root), repo_id=REPO, checkpoint=str(expert), objects=list(TEST_OBJECTS),
                episodes_per_object=3, episode_steps=EPISODE_STEPS, shard_episodes=2, keep_all=True,
                progress=False, seed=7)
    base.update(kw)
    return CollectConfig(**base)


@pytest.fixture(scope="module")
def collected(tmp_path_factory, expert_dir):
    from lerobot_telecatch.expert.collect import run

    root = tmp_path_factory.mktemp("collect") / "ds"
    assert run(_cfg(root, expert_dir)) == 0
    return root


def _episodes(root: Path) -> list[dict]:
    return [json.loads(line) for line in (root / "meta" / "telecatch_episodes.jsonl").read_text().splitlines()]


def _resimulate(expert_dir: Path, meta: dict) -> dict:
    """Roll the env + expert again from the episode's recorded seed; what the env produced, per step."""
    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_env_telecatch.config import CatchConfig
    from lerobot_env_telecatch.objects import get_object
    from lerobot_telecatch.expert.checkpoint import ExpertPolicy
    from lerobot_telecatch.expert.evaluate import run_expert_episode

    expert = ExpertPolicy.load(expert_dir)
    env = TelecatchEnv(hand="shadow", object=get_object(meta["object"]),
                       config=CatchConfig(episode_steps=EPISODE_STEPS, visual_meshes=False), render_mode=None)
    out = defaultdict(list)

    def on_step(obs, action, reward, terminated, truncated, info):
        out["observation.state"].append(obs["agent_pos"])
        out["observation.environment_state"].append(obs["environment_state"])
        out["observation.point_cloud"].append(obs["point_cloud"])
        out["action"].append(action)
        out["next.reward"].append([reward])
        out["next.success"].append([info["is_success"]])
        out["next.done"].append([terminated or truncated])
        out["dropped"].append(info["dropped"])

    run_expert_episode(env, expert, list(expert.meta.objects).index(meta["object"]), len(expert.meta.objects),
                       meta["seed"], on_step)
    out["final_env_state"] = env.environment_state()
    env.close()
    return {k: np.asarray(v) for k, v in out.items()}


def test_reads_back_frame_by_frame_with_delta_timestamps(collected, expert_dir):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_telecatch.core.dataset_schema import store_cloud
    from lerobot_telecatch.expert.quality import quality_from_env_states

    episodes = _episodes(collected)
    assert [e["episode_index"] for e in episodes] == list(range(6))
    # 5:1 per object -> with 3 episodes: the last slot of each object is val; train episodes come first
    assert [(e["split"], e["object"], e["slot"]) for e in episodes] == (
        [("train", o, s) for o in TEST_OBJECTS for s in (0, 1)] + [("val", o, 2) for o in TEST_OBJECTS])
    delta = {"observation.state": [-DT, 0.0], "action": [0.0, DT, 2 * DT]}
    ds = LeRobotDataset(REPO, root=collected, delta_timestamps=delta)
    assert ds.meta.total_episodes == 6 and ds.fps == 60 and ds.meta.robot_type == "shadow"
    assert ds.meta.features["observation.point_cloud"]["shape"] == (1300, 3)
    assert ds.meta.features["observation.point_cloud"]["dtype"] == "float32"
    assert "object_lin_vel_z" in ds.meta.features["observation.environment_state"]["names"]
    by_episode = defaultdict(dict)
    for i in range(len(ds)):
        item = ds[i]
        by_episode[int(item["episode_index"])][int(item["frame_index"])] = item
    from lerobot_env_telecatch.objects import get_object

    n_checked = 0
    for meta in episodes:
        sim = _resimulate(expert_dir, meta)
        T = len(sim["action"])
        frames = by_episode[meta["episode_index"]]
        assert sorted(frames) == list(range(T)) and T == meta["n_frames"]
        for t in range(T):
            item = frames[t]
            for key in ("observation.environment_state", "next.reward", "next.success", "next.done"):
                np.testing.assert_array_equal(item[key].numpy(), sim[key][t].astype(item[key].numpy().dtype),
                                              err_msg=f"{key} ep {meta['episode_index']} t {t}")
            # the cloud: the env's on the storage grid (core.dataset_schema), within 0.49 mm of it
            cloud = item["observation.point_cloud"].numpy()
            assert cloud.dtype == np.float32
            np.testing.assert_array_equal(cloud, store_cloud(sim["observation.point_cloud"][t]))
            assert np.abs(cloud - sim["observation.point_cloud"][t]).max() <= 0.5e-3
            # delta_timestamps: state at t-1 and t, actions t, t+1, t+2 (padded past the episode's ends)
            for k, dt in enumerate((-1, 0)):
                pad = bool(item["observation.state_is_pad"][k])
                assert pad == (t + dt < 0)
                if not pad:
                    np.testing.assert_array_equal(item["observation.state"][k].numpy(),
                                                  sim["observation.state"][t + dt].astype(np.float32))
            for k in range(3):
                pad = bool(item["action_is_pad"][k])
                assert pad == (t + k >= T)
                if not pad:
                    np.testing.assert_array_equal(item["action"][k].numpy(), sim["action"][t + k].astype(np.float32))
            assert int(item["episode_split"]) == (meta["split"] == "val")
            assert item["task"] == get_object(meta["object"]).task
            n_checked += 1
        # the recorded verdict is Q(tau) of what the env produced
        v = quality_from_env_states(sim["dropped"], sim["final_env_state"], meta["delta"])
        assert v.accepted == meta["q_accepted"] and v.dropped == meta["dropped"]
        assert v.final_distance == pytest.approx(meta["final_object_palm_distance"], abs=1e-12)
        assert bool(sim["next.done"][-1][0])
    assert n_checked == ds.meta.total_frames == len(ds)


def test_metadata_card_and_split_lists(collected):
    col = json.loads((collected / "meta" / "telecatch_collection.json").read_text())
    assert col["hand"] == "shadow" and col["objects"] == TEST_OBJECTS
    assert col["split_episodes"] == {"train": [0, 1, 2, 3], "val": [4, 5]}
    info = json.loads((collected / "meta" / "info.json").read_text())
    assert info["splits"] == {"train": "0:4", "val": "4:6"}  # LeRobot's own split field
    assert col["quality"]["delta_m"] == 0.1 and col["quality"]["filter_enabled"] is False
    assert col["storage"]["point_cloud_grid_m"] == 2.0 ** -10
    import mujoco

    assert col["software"]["mujoco"] == mujoco.__version__   # the physics that made the episodes
    for name in TEST_OBJECTS:
        c = col["counts"]["per_object"][name]
        assert (c["kept"], c["train"], c["val"], c["discarded"]) == (3, 2, 1, 0)
    eps = _episodes(collected)
    for e in eps:
        assert {"hand", "object", "seed", "launch_mode", "split", "launch", "randomization"} <= set(e)
        assert e["launch_mode"] == "throw" and e["hand"] == "shadow"
    card = (collected / "README.md").read_text()
    assert card.startswith("---\nlicense: apache-2.0")
    assert "Q(tau)" in card and "delta = 0.1 m" in card and "keep_all" in card
    for name in TEST_OBJECTS:
        assert f"| {name} | catch the falling {name} |" in card
    assert "`object_lin_vel_x`" in card and "(1300, 3)" in card and "Citation" in card
    assert not Path(f"{collected}.parts").exists()  # work folder removed after the merge


def test_filter_keeps_only_passing_trajectories_and_counts_discards(tmp_path, expert_dir, collected):
    """Same seed as the keep_all run, so each slot's first attempt is the episode recorded there: delta is
    chosen between its final distances, and which slots are kept / discarded is known in advance."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_telecatch.expert.collect import run

    first = {(e["object"], e["slot"]): e for e in _episodes(collected)}
    near = sorted(e["final_object_palm_distance"] for e in first.values() if not e["dropped"])
    assert len(near) >= 2 and near[0] < near[-1], "degenerate fixture: no spread of final distances"
    delta = 0.5 * (near[0] + near[-1])
    passes = {k for k, e in first.items() if not e["dropped"] and e["final_object_palm_distance"] < delta}
    assert 0 < len(passes) < len(first)

    root = tmp_path / "ds"
    assert run(_cfg(root, expert_dir, keep_all=False, delta=delta, max_attempts=2)) == 0
    eps = _episodes(root)
    col = json.loads((root / "meta" / "telecatch_collection.json").read_text())
    ds = LeRobotDataset(REPO, root=root)
    assert ds.meta.total_episodes == len(eps) > 0
    kept = {(e["object"], e["slot"]): e for e in eps}
    for key, e in kept.items():
        assert e["q_accepted"] and not e["dropped"] and e["final_object_palm_distance"] < delta
        # every attempt before the kept one failed Q(tau), and says why
        assert all(not a["accepted"] and a["reason"] in ("dropped", "too_far") for a in e["attempts"][:-1])
        assert e["attempts"][0]["seed"] == first[key]["seed"]
    for key in passes:  # first attempts that pass are kept as they are
        assert kept[key]["attempt"] == 0 and kept[key]["seed"] == first[key]["seed"]
        assert kept[key]["final_object_palm_distance"] == first[key]["final_object_palm_distance"]
    for key in set(first) - passes:  # the others are discarded: refilled by attempt 1 or left empty
        assert key not in kept or kept[key]["attempt"] == 1
    for name in TEST_OBJECTS:
        c = col["counts"]["per_object"][name]
        n_kept = sum(1 for k in kept if k[0] == name)
        n_fail_first = sum(1 for k in first if k[0] == name and k not in passes)
        assert c["kept"] == n_kept and c["kept"] + c["unfilled_slots"] == 3
        assert c["discarded"] == c["dropped"] + c["too_far"] == c["attempts"] - c["kept"]
        assert c["discarded"] >= n_fail_first and c["q_passed"] == c["kept"]
    assert col["counts"]["total"]["discarded"] > 0
    assert col["quality"] == {**col["quality"], "delta_m": delta, "filter_enabled": True}


def _writer_internals() -> tuple:
    """The LeRobot / datasets attributes the lean writer replaces while it is active."""
    from datasets import arrow_dataset
    from lerobot.datasets import dataset_metadata, dataset_writer
    from lerobot.datasets.compute_stats import RunningQuantileStats

    return (arrow_dataset.generate_fingerprint, dataset_writer.embed_images, dataset_writer.pq,
            dataset_metadata.write_stats, RunningQuantileStats._compute_quantiles)


def test_merged_dataset_is_compact_and_reads_with_pyarrow_pandas_and_datasets(collected):
    """<= 8 KB per frame; the parquet read by pyarrow, pandas and ``datasets`` directly gives the cloud
    LeRobot hands out, on the storage grid; the merged stats.json is in metres (checked with numpy)."""
    import datasets
    import pandas as pd
    import pyarrow as pa

    from lerobot_telecatch.core.dataset_schema import CLOUD_GRID_M
    import pyarrow.parquet as pq
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    files = sorted((collected / "data").rglob("*.parquet"))
    n_frames = json.loads((collected / "meta" / "info.json").read_text())["total_frames"]
    assert sum(f.stat().st_size for f in files) / n_frames <= 8000
    md = pq.ParquetFile(files[0]).metadata
    leaf = next(md.row_group(0).column(c) for c in range(md.num_columns)
                if md.row_group(0).column(c).path_in_schema.startswith("observation.point_cloud"))
    assert "BYTE_STREAM_SPLIT" in leaf.encodings and leaf.compression == "ZSTD"
    table = pa.concat_tables([pq.read_table(f) for f in files])
    clouds = np.asarray(table.column("observation.point_cloud").to_pylist(), dtype=np.float64)  # (T, 1300, 3)
    assert table.schema.field("observation.point_cloud").type.storage_type.value_type.value_type == pa.float32()
    np.testing.assert_array_equal(clouds / CLOUD_GRID_M, np.round(clouds / CLOUD_GRID_M))  # on the grid
    frame = pd.read_parquet(files[0])
    first = np.stack(frame["observation.point_cloud"].iloc[0])
    assert first.dtype == np.float32 and np.array_equal(first.astype(np.float64), clouds[0])
    hf = datasets.Dataset.from_parquet([str(f) for f in files])
    ds = LeRobotDataset(REPO, root=collected)
    for i in (0, n_frames // 2, n_frames - 1):
        ours = ds[i]["observation.point_cloud"]
        assert ours.dtype == torch.float32 and np.array_equal(ours.numpy().astype(np.float64), clouds[i])
        assert np.array_equal(np.asarray(hf[i]["observation.point_cloud"], dtype=np.float64), clouds[i])
    stats = json.loads((collected / "meta" / "stats.json").read_text())["observation.point_cloud"]
    flat = clouds.reshape(-1, 3)
    np.testing.assert_array_equal(np.asarray(stats["min"]), flat.min(0))
    np.testing.assert_array_equal(np.asarray(stats["max"]), flat.max(0))
    np.testing.assert_allclose(stats["mean"], flat.mean(0), atol=1e-5)  # (float32 sums in LeRobot: ~3 um)
    assert stats["count"] == [n_frames]


def test_lean_writer_is_lerobots_plain_writer_on_another_lerobot_version(monkeypatch):
    import warnings

    from lerobot_telecatch.core import lerobot_version
    from lerobot_telecatch.core.dataset_schema import dataset_features
    from lerobot_telecatch.expert.lean_writer import PATCH_NAME, lean_lerobot_writer

    monkeypatch.setattr(lerobot_version, "installed_lerobot_version", lambda: "0.7.0")
    monkeypatch.setattr(lerobot_version, "_warned", set())
    originals = _writer_internals()
    features = dataset_features(["q"], ["a"], n_points=4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(2):
            with lean_lerobot_writer(features):
                assert _writer_internals() == originals  # nothing patched
    relevant = [w for w in caught if PATCH_NAME in str(w.message)]
    assert len(relevant) == 1 and "0.7.0" in str(relevant[0].message)


def test_lean_writer_settings_write_what_lerobots_writer_writes(tmp_path):
    """The collector's shard writer skips no-op costs of LeRobot's ``save_episode`` (image embedding
    without images, content fingerprints, dictionary pages for the cloud, repeated cumsums, a stats.json
    per episode): the parquet tables and the episode and dataset stats must stay LeRobot's, and every
    patch must be undone afterwards."""
    import contextlib

    import pyarrow.parquet as pq
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_telecatch.core.dataset_schema import dataset_features, make_frame
    from lerobot_telecatch.expert.lean_writer import lean_lerobot_writer

    features = dataset_features([f"q{i}" for i in range(5)], [f"a{i}" for i in range(4)], n_points=40)
    rng = np.random.default_rng(3)
    episodes = [[(dict(agent_pos=rng.normal(size=5), environment_state=rng.normal(size=31),
                       point_cloud=rng.normal(size=(40, 3))), rng.normal(size=4)) for _ in range(n)] for n in (7, 5)]
    patched = _writer_internals
    originals = patched()

    def write(root: Path, lean: bool) -> Path:
        with lean_lerobot_writer(features) if lean else contextlib.nullcontext():
            if lean:
                assert all(a is not b for a, b in zip(patched(), originals))
            ds = LeRobotDataset.create("test/lean", fps=60, features=features, root=root, use_videos=False)
            for frames in episodes:
                for t, (obs, action) in enumerate(frames):
                    ds.add_frame(make_frame(obs, action, 0.5 * t, False, t == len(frames) - 1, 0, "catch"))
                ds.save_episode()
            ds.finalize()
        return root

    plain, lean = write(tmp_path / "plain", False), write(tmp_path / "lean", True)
    assert patched() == originals
    files = sorted(p.relative_to(plain) for p in (plain / "data").rglob("*.parquet"))
    assert files and files == sorted(p.relative_to(lean) for p in (lean / "data").rglob("*.parquet"))
    for f in files:
        assert pq.read_table(plain / f).equals(pq.read_table(lean / f))
        assert pq.ParquetFile(lean / f).num_row_groups == pq.ParquetFile(plain / f).num_row_groups
    assert json.loads((plain / "meta" / "stats.json").read_text()) == json.loads((lean / "meta" / "stats.json").read_text())
    plain_eps, lean_eps = (pq.read_table(next((r / "meta" / "episodes").rglob("*.parquet"))) for r in (plain, lean))
    assert plain_eps.equals(lean_eps)  # per-episode stats (quantiles included) too


def test_collection_records_how_often_actions_sit_at_their_bounds(collected):
    """The report in the metadata equals the fractions computed here from LeRobot's own reader, the card
    says it, and the real ``telecatch check-actions`` exits 1 exactly when a dimension is over the limit."""
    import subprocess
    import sys

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    col = json.loads((collected / "meta" / "telecatch_collection.json").read_text())
    rep = col["action_saturation"]
    ds = LeRobotDataset(REPO, root=collected)
    actions = torch.stack([torch.as_tensor(a) for a in ds.hf_dataset["action"]]).double().numpy()  # (N, A)
    expected = ((actions <= -0.998) | (actions >= 0.998)).mean(axis=0)
    names = ds.meta.features["action"]["names"]
    assert rep["frames"] == len(actions) and set(rep["fraction_at_bound"]) == set(names)
    assert np.allclose([rep["fraction_at_bound"][n] for n in names], expected, atol=1e-4)
    over = {n for n, f in zip(names, expected) if f > 0.2}
    assert set(rep["over_limit"]) == over and rep["passed"] == (not over)
    card = (collected / "README.md").read_text()
    assert "telecatch check-actions --root=<this dataset>" in card
    assert (f"{len(over)} of {len(names)} dimensions" in card) if over else ("no dimension in more than 20%" in card)
    out = subprocess.run([sys.executable, "-m", "lerobot_telecatch.cli", "check-actions", f"--root={collected}"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == (1 if over else 0), out.stderr
    assert ("warning:" in out.stdout) == bool(over)


def test_parquet_read_on_the_calling_thread_equals_pyarrows_read_table(collected):
    """``expert.parquet_read.read_table`` (what ``check-actions`` and the merge read with, so no arrow
    pool thread outlives a read) gives pyarrow's own ``pq.read_table``: every data file, whole and one
    column, the extension-typed cloud column included."""
    import pyarrow.parquet as pq

    from lerobot_telecatch.expert.parquet_read import read_table

    files = sorted((collected / "data").rglob("*.parquet"))
    assert files
    for f in files:
        ours, theirs = read_table(f), pq.read_table(f)
        assert ours.schema.equals(theirs.schema, check_metadata=True) and ours.equals(theirs)
        assert "observation.point_cloud" in ours.column_names
        assert read_table(f, columns=["action"]).equals(pq.read_table(f, columns=["action"]))
