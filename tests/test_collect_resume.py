"""Kill-and-resume and determinism of ``telecatch collect``.

A real ``telecatch collect`` subprocess (2 workers) is SIGKILLed mid-run; its finished shards must open
with LeRobot, its workers must die with it, and ``--resume`` must then produce exactly (frame by frame)
the dataset of an uninterrupted run with the same seed (collected with a different worker count).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from test_collect_support import EPISODE_STEPS, TEST_OBJECTS, make_tiny_expert

REPO = "test/telecatch-resume"
ARGS = dict(repo_id=REPO, episodes_per_object=3, episode_steps=EPISODE_STEPS, shard_episodes=2, keep_all=True,
            seed=11)


def _cfg(root: Path, expert: Path, **kw):
    from lerobot_telecatch.expert.collect import CollectConfig

    return CollectConfig(root=str(root), checkpoint=str(expert), objects=list(TEST_OBJECTS), progress=False,
                         **{**ARGS, **kw})


def _session_pids(sid: int) -> list[int]:
    """Live (non-zombie) processes of session ``sid`` (the subprocess was started in its own session)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(d.name))
    return pids


def assert_same_dataset(a: Path, b: Path) -> int:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    da, db = LeRobotDataset(REPO, root=a), LeRobotDataset(REPO, root=b)
    assert (da.meta.total_episodes, da.meta.total_frames) == (db.meta.total_episodes, db.meta.total_frames)
    assert list(da.meta.tasks.index) == list(db.meta.tasks.index)
    for i in range(len(da)):
        x, y = da[i], db[i]
        assert x.keys() == y.keys()
        for k in x:
            if hasattr(x[k], "numpy"):
                np.testing.assert_array_equal(x[k].numpy(), y[k].numpy(), err_msg=f"frame {i} {k}")
            else:
                assert x[k] == y[k], (i, k)
    ea = (a / "meta" / "telecatch_episodes.jsonl").read_text()
    assert ea == (b / "meta" / "telecatch_episodes.jsonl").read_text()
    ca, cb = (json.loads((r / "meta" / "telecatch_collection.json").read_text()) for r in (a, b))
    assert ca["counts"] == cb["counts"] and ca["split_episodes"] == cb["split_episodes"]
    return len(da)


def test_episode_seeds_are_a_pure_function():
    from lerobot_telecatch.expert.shards import episode_seed

    assert episode_seed(0, "ball", 5, 0) == episode_seed(0, "ball", 5, 0)
    seeds = {episode_seed(s, o, slot, a) for s in (0, 1) for o in TEST_OBJECTS for slot in range(20) for a in range(3)}
    assert len(seeds) == 2 * 2 * 20 * 3  # every (seed, object, slot, attempt) gets its own env seed


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """(expert folder, dataset root) of an uninterrupted collection with 2 workers."""
    from lerobot_telecatch.expert.collect import run

    base = tmp_path_factory.mktemp("resume")
    expert = make_tiny_expert(base / "expert")
    ref = base / "ref"
    assert run(_cfg(ref, expert, workers=2)) == 0
    return expert, ref


def test_sigkill_mid_run_then_resume_equals_uninterrupted_run(tmp_path, capsys, reference):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_telecatch.expert.collect import run
    from lerobot_telecatch.expert.journal import read_record
    from lerobot_telecatch.expert.shards import WorkDir, plan_units

    expert, ref = reference

    # the same collection in a real CLI subprocess, SIGKILLed once its first shard is finalized
    root = tmp_path / "killed"
    cmd = [sys.executable, "-m", "lerobot_telecatch.cli", "collect", f"--root={root}", f"--checkpoint={expert}",
           f"--objects=[{','.join(TEST_OBJECTS)}]", "--workers=2", "--throttle_s=1.0", "--progress=false",
           *[f"--{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in ARGS.items()]]
    log = open(tmp_path / "killed.log", "wb")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            env={**os.environ, "HF_HUB_OFFLINE": "1"})
    work = WorkDir(f"{root}.parts")
    units = plan_units(list(TEST_OBJECTS), 3, 2, n_val=1)
    try:
        deadline = time.time() + 150
        while not any(work.is_done(u) for u in units):
            assert proc.poll() is None, (tmp_path / "killed.log").read_text()[-3000:]
            assert time.time() < deadline, "no shard was finalized in time"
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)  # the collector only: its workers must die with it
        proc.wait(timeout=30)
        t0 = time.time()
        while _session_pids(proc.pid) and time.time() - t0 < 20:
            time.sleep(0.1)
        assert not _session_pids(proc.pid), "collect workers outlived their killed parent"
    finally:
        if _session_pids(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        log.close()

    # mid-run: no merged dataset, some units finished, others not
    assert not root.exists() and work.manifest.exists()
    done = [u for u in units if work.is_done(u)]
    assert 1 <= len(done) < len(units)
    for u in done:  # every finalized shard opens with LeRobot
        meta = work.unit_meta(u)
        ds = LeRobotDataset(f"{REPO}-{u.repo_suffix}", root=work.shard_dir(u))
        assert ds.meta.total_episodes == meta["n_episodes"] == len(u.slots)
        assert len(ds) == meta["n_frames"] and ds[len(ds) - 1]["observation.point_cloud"].shape == (1300, 3)
    journaled = {u.name: work.journaled_slots(u) for u in units if not work.is_done(u)}
    for u in units:
        for s in journaled.get(u.name, []):
            meta, frames = read_record(work.record_path(u, s))
            assert meta["slot"] == s and frames["point_cloud"].shape[1:] == (1300, 3)
    n_saved = sum(len(u.slots) for u in done) + sum(len(v) for v in journaled.values())

    # a plain rerun refuses to clobber the interrupted run; a resume with other settings refuses too
    with pytest.raises(FileExistsError, match="--resume"):
        run(_cfg(root, expert))
    with pytest.raises(ValueError, match="delta"):
        run(_cfg(root, expert, resume=True, delta=0.2))

    capsys.readouterr()
    assert run(_cfg(root, expert, resume=True, workers=1)) == 0
    assert f"resuming: {n_saved}/6 episode slots already done" in capsys.readouterr().out
    assert not work.root.exists()
    assert assert_same_dataset(ref, root) == LeRobotDataset(REPO, root=ref).meta.total_frames
    # a finished collection: --resume is a no-op
    assert run(_cfg(root, expert, resume=True)) == 0


def test_two_machines_collect_halves_then_merge(tmp_path, capsys, reference):
    """--num_nodes / --node_index split the units; gathering both work folders and --resume merges them."""
    import shutil

    from lerobot_telecatch.expert.collect import run

    expert, ref = reference
    root = tmp_path / "ds"
    parts = [tmp_path / f"machine{i}" / "ds.parts" for i in range(2)]
    for i in range(2):
        assert run(_cfg(root, expert, num_nodes=2, node_index=i, work_dir=str(parts[i]))) == 0
        assert "units of other nodes are not in" in capsys.readouterr().out
    assert not root.exists()
    for unit_dir in (parts[1] / "units").glob("*/*/*"):  # copy machine 1's finished units to machine 0
        dst = parts[0] / unit_dir.relative_to(parts[1])
        if not dst.exists():
            shutil.copytree(unit_dir, dst)
    assert run(_cfg(root, expert, resume=True, work_dir=str(parts[0]))) == 0
    assert assert_same_dataset(ref, root) > 0
