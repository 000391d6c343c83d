"""Work plan and shards of ``telecatch collect`` (shards are written with ``lean_writer.py`` and merged by
``merge.py``).

Each object's episodes are numbered by *slot* 0..N-1 (N = ``episodes_per_object``). A slot is filled by
the first of up to ``max_attempts`` seeded rollouts that passes Q(tau); its seeds are a pure function of
(seed, object, slot, attempt) (``episode_seed``), so the data never depends on the number of workers,
on which worker ran a slot, or on interruptions. The last ``n_val`` slots of each object (5:1 by
default, the paper's train/val ratio) are the validation split.

Slots are grouped in *units* of up to ``shard_episodes`` consecutive slots of one object and one split.
Work folder layout (``<root>.parts`` by default)::

    manifest.json                       what is being collected (checked on --resume)
    units/<split>/<oi>-<object>/block-<b>/
        journal/slot-<s>.npz            one atomically written record per finished slot (journal.py)
        shard/                          a finalized LeRobotDataset of the unit's kept episodes,
            telecatch_unit.json         + the unit's episode metadata; the folder appears atomically
                                        (built in shard.tmp/, finalized, then renamed)

A unit's journal is deleted once its shard exists. The final dataset is the shards merged in
(split, object, block) order with LeRobot's own ``aggregate_datasets``, the same order for any worker
count: all train units (object by object), then all val units, so each split is a contiguous episode
range (recorded in ``meta/info.json`` ``splits``).
"""
from __future__ import annotations

import json
import os
import shutil
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.dataset_schema import FPS, SPLITS, make_frame
from .journal import atomic_write_json, is_readable, read_record, remove_temporaries
from .lean_writer import lean_lerobot_writer
from .merge import merge_datasets, write_split_ranges

UNIT_META = "telecatch_unit.json"
SEED_SPACE = 2**31 - 1


def episode_seed(seed: int, object_name: str, slot: int, attempt: int) -> int:
    """The env seed of one rollout: a pure function of (run seed, object name, slot, attempt)."""
    entropy = [int(seed) & 0xFFFFFFFF, zlib.crc32(object_name.encode()), int(slot), int(attempt)]
    return int(np.random.SeedSequence(entropy).generate_state(1, np.uint32)[0]) % SEED_SPACE


def n_val_episodes(episodes_per_object: int, val_fraction: float) -> int:
    """Validation slots per object: round(N * val_fraction), at least 1 when N >= 2 and val_fraction > 0."""
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction={val_fraction}; expected 0 <= val_fraction < 1")
    n = int(round(episodes_per_object * val_fraction))
    if val_fraction > 0 and episodes_per_object >= 2:
        n = max(n, 1)
    return min(n, max(episodes_per_object - 1, 0))


@dataclass(frozen=True)
class Unit:
    split: str            # "train" | "val"
    object_index: int
    object: str
    block: int
    slots: tuple[int, ...]

    @property
    def name(self) -> str:
        return f"{self.split}/{self.object_index:02d}-{self.object}/block-{self.block:05d}"

    @property
    def repo_suffix(self) -> str:
        return f"{self.split}-{self.object_index:02d}-{self.block:05d}"


def plan_units(objects: list[str], episodes_per_object: int, shard_episodes: int, n_val: int = 0) -> list[Unit]:
    """Units in merge order: every object's train slots, then every object's val slots, so that each split
    is one contiguous range of episode indices in the merged dataset (LeRobot's ``info.json`` ``splits``)."""
    if episodes_per_object < 1:
        raise ValueError(f"episodes_per_object={episodes_per_object}; expected >= 1")
    if shard_episodes < 1:
        raise ValueError(f"shard_episodes={shard_episodes}; expected >= 1")
    if not 0 <= n_val < max(episodes_per_object, 2):
        raise ValueError(f"n_val={n_val} of {episodes_per_object} episodes per object")
    ranges = {"train": range(0, episodes_per_object - n_val), "val": range(episodes_per_object - n_val,
                                                                        episodes_per_object)}
    units = []
    for split in SPLITS:
        for oi, name in enumerate(objects):
            slots = list(ranges[split])
            for b, start in enumerate(range(0, len(slots), shard_episodes)):
                units.append(Unit(split, oi, name, b, tuple(slots[start:start + shard_episodes])))
    return units


class WorkDir:
    """Paths and state of a collection's work folder."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    @property
    def manifest(self) -> Path:
        return self.root / "manifest.json"

    def unit_dir(self, unit: Unit) -> Path:
        return self.root / "units" / unit.name

    def journal_dir(self, unit: Unit) -> Path:
        return self.unit_dir(unit) / "journal"

    def record_path(self, unit: Unit, slot: int) -> Path:
        return self.journal_dir(unit) / f"slot-{slot:06d}.npz"

    def shard_dir(self, unit: Unit) -> Path:
        return self.unit_dir(unit) / "shard"

    def is_done(self, unit: Unit) -> bool:
        return (self.shard_dir(unit) / UNIT_META).exists()

    def unit_meta(self, unit: Unit) -> dict:
        return json.loads((self.shard_dir(unit) / UNIT_META).read_text())

    def journaled_slots(self, unit: Unit) -> list[int]:
        """Slots of ``unit`` with a complete journal record (leftover temporaries are removed)."""
        folder = self.journal_dir(unit)
        remove_temporaries(folder)
        done = []
        for slot in unit.slots:
            p = self.record_path(unit, slot)
            if p.exists():
                if is_readable(p):
                    done.append(slot)
                else:  # cannot happen with atomic writes, but never trust a damaged record
                    p.unlink()
        return done

    def slot_summaries(self, unit: Unit) -> list[dict]:
        """Episode-slot metadata of a unit: from its shard if finished, else from its journal."""
        if self.is_done(unit):
            return self.unit_meta(unit)["slots"]
        return [read_record(self.record_path(unit, s))[0] for s in self.journaled_slots(unit)]


def build_shard(work: WorkDir, unit: Unit, repo_id: str, features: dict, robot_type: str) -> dict:
    """Turn a unit's complete journal into a finalized LeRobot shard (atomically); returns its metadata."""
    final = work.shard_dir(unit)
    if work.is_done(unit):
        return work.unit_meta(unit)
    missing = sorted(set(unit.slots) - set(work.journaled_slots(unit)))
    if missing:
        raise RuntimeError(f"unit {unit.name}: slots {missing} are not journaled yet")
    tmp = final.with_name("shard.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    if final.exists():  # an interrupted rename cannot leave this, but a half-deleted folder could
        shutil.rmtree(final)
    slots, episodes = [], []
    with lean_lerobot_writer(features):
        _write_episodes(work, unit, repo_id, features, robot_type, tmp, slots, episodes)
    tmp.mkdir(parents=True, exist_ok=True)
    unit_meta = {"unit": unit.name, "split": unit.split, "object": unit.object, "object_index": unit.object_index,
                 "block": unit.block,
                 "n_episodes": len(episodes), "n_frames": int(sum(m["n_frames"] for m in episodes)),
                 "slots": slots, "episodes": episodes}
    atomic_write_json(tmp / UNIT_META, unit_meta)
    os.replace(tmp, final)
    shutil.rmtree(work.journal_dir(unit), ignore_errors=True)
    return unit_meta


def _write_episodes(work: WorkDir, unit: Unit, repo_id: str, features: dict, robot_type: str, tmp: Path,
                    slots: list, episodes: list):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = None
    for slot in unit.slots:
        meta, frames = read_record(work.record_path(unit, slot))
        slots.append(meta)
        if frames is None:
            continue
        if dataset is None:
            dataset = LeRobotDataset.create(f"{repo_id}-{unit.repo_suffix}", fps=FPS,
                                            features=features, root=tmp, robot_type=robot_type, use_videos=False)
        _add_episode(dataset, frames, SPLITS.index(meta["split"]), meta["task"])
        episodes.append(meta)
    if dataset is not None:
        dataset.finalize()
    return dataset


def _add_episode(dataset, frames: dict, split: int, task: str) -> None:
    """One journaled episode (``frames``: the journal's (T, ...) arrays) into ``dataset``, saved."""
    for t in range(len(frames["action"])):
        obs = {"agent_pos": frames["state"][t], "environment_state": frames["environment_state"][t],
               "point_cloud": frames["point_cloud"][t]}
        dataset.add_frame(make_frame(obs, frames["action"][t], float(frames["reward"][t]), bool(frames["success"][t]),
                                     bool(frames["done"][t]), split, task))
    dataset.save_episode()


def merge_shards(work: WorkDir, units: list[Unit], repo_id: str, out_root: Path) -> list[dict]:
    """Merge the units' shards (in plan order) into ``out_root`` with LeRobot's ``aggregate_datasets``.

    Returns the merged dataset's episode metadata, in episode-index order.
    """
    roots, repo_ids, episodes = [], [], []
    for unit in units:
        meta = work.unit_meta(unit)
        if meta["n_episodes"] == 0:
            continue
        roots.append(work.shard_dir(unit))
        repo_ids.append(f"{repo_id}-{unit.repo_suffix}")
        episodes.extend(meta["episodes"])
    if not roots:
        raise RuntimeError("no episode passed Q(tau): nothing to merge (see the discard counts; try a better "
                           "expert, a larger --delta, or --keep_all for a debug dataset)")
    merge_datasets(repo_ids, roots, repo_id, Path(out_root))
    write_split_ranges(Path(out_root), episodes)
    return [{"episode_index": i, **m} for i, m in enumerate(episodes)]
