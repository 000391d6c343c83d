"""``telecatch collect``: roll the expert out, keep the trajectories that pass Q(tau), write LeRobotDataset v3.

Per object, ``episodes_per_object`` episode slots are filled (paper: 5000 train + 1000 val successful
trajectories per object); a slot takes the first of up to ``max_attempts`` seeded rollouts with
Q(tau) = 1 (``quality.py``: no drop and final object-palm distance < ``delta``); the rejected rollouts
are counted as discarded (per object, by reason). The env runs with the paper's randomisation (launch
position / velocity / spin, object and hand mass, friction, object scale, joint-position noise; see
``lerobot_env_telecatch.config``) and the 1300-point depth-camera cloud.

Several ``--workers`` processes each take whole units (``shard_episodes`` consecutive slots of one
object), journal every finished slot atomically, turn each finished unit into a finalized LeRobot shard,
and at the end the shards are merged with LeRobot's ``aggregate_datasets`` into ``--root``. A run that is
interrupted (even by SIGKILL) keeps every finished slot: ``--resume`` continues from there and produces
the same dataset as an uninterrupted run (seeds depend only on (seed, object, slot, attempt)).

The last ``round(N / 6)`` slots of each object are the validation split (the paper's 5:1); train episodes
come first in the merged dataset, so ``meta/info.json`` ``splits`` holds both as episode ranges, and every
frame carries ``episode_split`` (0 = train, 1 = val).

Besides LeRobot's files the dataset gets ``meta/telecatch_episodes.jsonl`` (one line per episode: hand,
object, slot, split, seed, launch mode and launch, randomisation draws, Q(tau) verdict, attempts),
``meta/telecatch_collection.json`` (settings, expert, kept / discarded counts) and a ``README.md`` card.

This module is the run's orchestration; ``collect_config`` holds what is collected, ``collect_worker`` the
rollouts and the worker pool, ``shards`` / ``lean_writer`` / ``merge`` the storage, ``collect_report``
the counts and the metadata files.
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

from ..core.dataset_schema import dataset_features
from .checkpoint import ExpertMeta
from .collect_config import (FINGERPRINT_FIELDS, CollectConfig, catch_config, check_config, file_sha256,  # noqa: F401
                             make_env, resolve_checkpoint)
from .collect_report import COLLECTION_META, EPISODES_META, Counts, on_message, write_metadata  # noqa: F401
from .collect_worker import collect_units, run_workers, slot_summary
from .journal import atomic_write_json
from .shards import Unit, WorkDir, merge_shards, n_val_episodes, plan_units


def _manifest(cfg: CollectConfig, checkpoint: Path, objects: list[str]) -> dict:
    fp = {k: getattr(cfg, k) for k in FINGERPRINT_FIELDS}
    fp["objects"] = list(objects)
    fp["expert_sha256"] = file_sha256(checkpoint / "expert.safetensors")
    return fp


def _check_resumable(cfg: CollectConfig, work: WorkDir, manifest: dict) -> None:
    if not cfg.resume and cfg.num_nodes == 1:
        raise FileExistsError(f"an interrupted collection is in {work.root}: pass --resume to continue it or "
                              "--overwrite to start again")
    old = json.loads(work.manifest.read_text())
    diff = {k: (old.get(k), v) for k, v in manifest.items() if old.get(k) != v}
    if diff:
        raise ValueError(f"--resume with different settings than the interrupted run in {work.root}: "
                         + ", ".join(f"{k}: was {a!r}, now {b!r}" for k, (a, b) in diff.items()))


def _prepare_work(cfg: CollectConfig, root: Path, work: WorkDir, manifest: dict) -> None:
    if cfg.overwrite:
        shutil.rmtree(root, ignore_errors=True)
        shutil.rmtree(work.root, ignore_errors=True)
    if root.exists():
        raise FileExistsError(f"{root} already exists (pass --overwrite to replace it, or another --root)")
    if work.manifest.exists():
        _check_resumable(cfg, work, manifest)
    else:
        if work.root.exists() and any(work.root.iterdir()):
            raise FileExistsError(f"{work.root} exists and is not a collection work folder")
        atomic_write_json(work.manifest, manifest)


def _count_stored(units: list[Unit], work: WorkDir, counts: Counts) -> int:
    """Add every stored slot of ``units`` to ``counts``; returns how many there are."""
    n = 0
    for unit in units:
        for s in work.slot_summaries(unit):
            counts.add(slot_summary(s))
            n += 1
    return n


def _pending_units(mine: list[Unit], work: WorkDir) -> list[Unit]:
    for unit in mine:
        if work.is_done(unit):
            shutil.rmtree(work.journal_dir(unit), ignore_errors=True)  # killed between rename and cleanup
    return [u for u in mine if not work.is_done(u)]


def _collect_pending(cfg: CollectConfig, checkpoint: Path, work: WorkDir, pending: list[Unit], features: dict,
                     counts: Counts, n_done: int, total: int) -> None:
    """Fill and shard the pending units, in this process or in ``cfg.workers`` worker processes."""
    from tqdm import tqdm

    n_workers = min(cfg.workers, len(pending))
    bar = tqdm(total=total, initial=n_done, desc=f"collect {cfg.hand}" + (f" x{n_workers}" if n_workers > 1 else ""),
               disable=not cfg.progress, file=sys.stderr, dynamic_ncols=True)
    try:
        if n_workers > 1:
            run_workers(cfg, str(checkpoint), work, pending, features, n_workers, lambda m: on_message(m, counts, bar))
        elif pending:
            collect_units(asdict(cfg), str(checkpoint), str(work.root), pending, features,
                          lambda m: on_message(m, counts, bar))
    finally:
        bar.close()


def _merge_and_describe(cfg: CollectConfig, root: Path, work: WorkDir, units: list[Unit], checkpoint: Path,
                        expert_meta: ExpertMeta, session_timing: dict, t0: float) -> tuple[Counts, dict]:
    """Merge every unit into <root>.merging with the dataset's metadata, then rename it to ``root`` (so
    ``root`` either does not exist or is complete). Returns the counts of the whole collection and the
    collection record written to ``meta/telecatch_collection.json``."""
    counts = Counts(cfg.objects)  # from what is stored (every node, every session)
    counts.timing = session_timing
    _count_stored(units, work, counts)
    merging = Path(f"{root}.merging")
    shutil.rmtree(merging, ignore_errors=True)
    t_merge = time.perf_counter()
    episodes = merge_shards(work, units, cfg.repo_id, merging)
    counts.timing["merge_s"] = time.perf_counter() - t_merge
    collection = write_metadata(cfg, merging, checkpoint, expert_meta, episodes, counts, time.time() - t0)
    os.replace(merging, root)
    if not cfg.keep_parts:
        shutil.rmtree(work.root, ignore_errors=True)
    return counts, collection


def _features(cfg: CollectConfig) -> dict:
    env = make_env(cfg, cfg.objects[0])
    try:
        return dataset_features(env.state_names, env.action_names, n_points=env.cfg.n_points,
                                env_state_names=env.env_state_names)
    finally:
        env.close()


def _resolve(cfg: CollectConfig) -> tuple[CollectConfig, Path, ExpertMeta]:
    """The checked config (objects resolved), the expert checkpoint folder and its metadata."""
    checkpoint = resolve_checkpoint(cfg)
    expert_meta = ExpertMeta(**json.loads((checkpoint / "expert.json").read_text()))
    if expert_meta.hand != cfg.hand:
        raise ValueError(f"the expert in {checkpoint} drives hand {expert_meta.hand!r}, not --hand={cfg.hand!r}")
    objects = list(cfg.objects) or list(expert_meta.objects)
    check_config(cfg, objects)
    return replace(cfg, objects=objects), checkpoint, expert_meta


def run(cfg: CollectConfig) -> int:
    t0 = time.time()
    cfg, checkpoint, expert_meta = _resolve(cfg)
    root = Path(cfg.root)
    work = WorkDir(cfg.work_dir or f"{root}.parts")
    if cfg.resume and (root / COLLECTION_META).exists():  # complete (killed at most before the parts cleanup)
        if work.root.exists() and not cfg.keep_parts:
            shutil.rmtree(work.root, ignore_errors=True)
        print(f"{root} is already complete; nothing to resume")
        return 0
    _prepare_work(cfg, root, work, _manifest(cfg, checkpoint, cfg.objects))
    units = plan_units(cfg.objects, cfg.episodes_per_object, cfg.shard_episodes,
                       n_val_episodes(cfg.episodes_per_object, cfg.val_fraction))
    mine = [u for i, u in enumerate(units) if i % cfg.num_nodes == cfg.node_index]
    counts = Counts(cfg.objects)
    n_done, pending = _count_stored(mine, work, counts), _pending_units(mine, work)
    total = sum(len(u.slots) for u in mine)
    if cfg.resume:
        print(f"resuming: {n_done}/{total} episode slots already done, {len(pending)}/{len(mine)} units pending")
    _collect_pending(cfg, checkpoint, work, pending, _features(cfg), counts, n_done, total)
    missing = [u.name for u in units if not work.is_done(u)]
    if missing:  # other nodes' units
        print(f"node {cfg.node_index}/{cfg.num_nodes}: its {len(mine)} units are done; {len(missing)} units of "
              f"other nodes are not in {work.root} yet. Gather every node's {work.root.name}/units there, then "
              "run the same command with --resume (and --num_nodes=1) to merge.")
        return 0
    counts, collection = _merge_and_describe(cfg, root, work, units, checkpoint, expert_meta, counts.timing, t0)
    print(counts.summary(root, cfg, collection["action_saturation"]))
    return 0
