"""Work plan, shards and merge of ``telecatch collect``.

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
(split, object, block) order with LeRobot's own ``aggregate_datasets``: the same order for any worker count: all train units (object by object), then all val units, so each split
is a contiguous episode range (recorded in ``meta/info.json`` ``splits``).
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .dataset_schema import FPS, SPLITS, make_frame
from .journal import atomic_write_json, is_readable, read_record, remove_temporaries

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
    with _quiet_datasets(), _no_image_embedding_without_images(features):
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


@contextlib.contextmanager
def _quiet_datasets():
    """No per-episode "Map" progress bars from ``datasets`` while a shard is written."""
    import datasets

    was_enabled = datasets.is_progress_bar_enabled()
    datasets.disable_progress_bars()
    try:
        yield
    finally:
        if was_enabled:
            datasets.enable_progress_bars()


@contextlib.contextmanager
def _no_image_embedding_without_images(features: dict):
    """LeRobot 0.6.1's writer runs ``embed_images`` (a row-by-row ``datasets.map`` of
    ``embed_table_storage``) on every episode; without image / video / audio features that map returns
    the table unchanged but costs about half of ``save_episode`` here. Skip it only in that case."""
    from lerobot.datasets import dataset_writer

    has_media = any(ft["dtype"] in ("image", "video", "audio") for ft in features.values())
    original = getattr(dataset_writer, "embed_images", None)
    if has_media or original is None:
        yield
        return
    dataset_writer.embed_images = lambda dataset: dataset
    try:
        yield
    finally:
        dataset_writer.embed_images = original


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
        split = SPLITS.index(meta["split"])
        for t in range(len(frames["action"])):
            obs = {"agent_pos": frames["state"][t], "environment_state": frames["environment_state"][t],
                   "point_cloud": frames["point_cloud"][t]}
            dataset.add_frame(make_frame(obs, frames["action"][t], float(frames["reward"][t]),
                                         bool(frames["success"][t]), bool(frames["done"][t]), split, meta["task"]))
        dataset.save_episode()
        episodes.append(meta)
    if dataset is not None:
        dataset.finalize()
    return dataset


def _stack_cells(values) -> np.ndarray:
    """A pandas column of (nested) ndarray cells -> one dense array (N, *shape)."""
    cells = [np.stack(list(v)) if isinstance(v, np.ndarray) and v.dtype == object else np.asarray(v) for v in values]
    return np.stack(cells)


def _nested_from_numpy(arr: np.ndarray, typ):
    import pyarrow as pa

    if isinstance(typ, pa.ExtensionType):
        return pa.ExtensionArray.from_storage(typ, _nested_from_numpy(arr, typ.storage_type))
    if not (pa.types.is_list(typ) or pa.types.is_fixed_size_list(typ) or pa.types.is_large_list(typ)):
        return pa.array(arr.reshape(-1), type=typ)
    n, size = arr.shape[0], arr.shape[1]
    child = _nested_from_numpy(arr.reshape(n * size, *arr.shape[2:]), typ.value_type)
    if pa.types.is_fixed_size_list(typ):
        return pa.FixedSizeListArray.from_arrays(child, type=typ)
    offsets = pa.array(np.arange(0, (n + 1) * size, size), type=pa.int64() if pa.types.is_large_list(typ) else pa.int32())
    return (pa.LargeListArray if pa.types.is_large_list(typ) else pa.ListArray).from_arrays(offsets, child, type=typ)


def _table_like(df, schema):
    """``df`` (as ``pd.read_parquet`` returns a LeRobot data file) -> an arrow table with ``schema``."""
    import pyarrow as pa

    arrays = []
    for f in schema:
        col = df[f.name]
        nested = pa.types.is_list(f.type) or pa.types.is_fixed_size_list(f.type) or isinstance(f.type, pa.ExtensionType)
        arrays.append(_nested_from_numpy(_stack_cells(col), f.type) if nested
                      else pa.array(col.to_numpy(), type=f.type, from_pandas=True))
    return pa.Table.from_arrays(arrays, schema=schema)


@contextlib.contextmanager
def _array2d_safe_aggregate(reference_data_file: Path):
    """LeRobot 0.6.1's ``aggregate_datasets`` re-reads data files with pandas and writes them back with
    ``pa.Table.from_pandas``, which cannot convert an Array2D column (our (1300, 3) point cloud: "Did not
    pass numpy.dtype object"). While aggregating, its parquet writer gets the table built against the
    source files' own arrow schema instead; everything else is LeRobot's code."""
    import pyarrow.parquet as pq
    from lerobot.datasets import aggregate, io_utils

    schema = pq.read_schema(reference_data_file)
    original = aggregate.to_parquet_one_row_group_per_episode

    def writer(df, path):
        if sorted(df.columns) != sorted(schema.names):
            return original(df, path)
        table = _table_like(df, schema)
        if "episode_index" in table.column_names:
            io_utils.write_table_one_row_group_per_episode(table, Path(path))
        else:
            pq.write_table(table, str(path))

    aggregate.to_parquet_one_row_group_per_episode = writer
    try:
        yield
    finally:
        aggregate.to_parquet_one_row_group_per_episode = original


def merge_shards(work: WorkDir, units: list[Unit], repo_id: str, out_root: Path) -> list[dict]:
    """Merge the units' shards (in plan order) into ``out_root`` with LeRobot's ``aggregate_datasets``.

    Returns the merged dataset's episode metadata, in episode-index order.
    """
    from lerobot.datasets.aggregate import aggregate_datasets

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
    reference = next(iter(sorted((roots[0] / "data").glob("*/*.parquet"))))
    with _array2d_safe_aggregate(reference):
        aggregate_datasets(repo_ids=repo_ids, aggr_repo_id=repo_id, roots=roots, aggr_root=Path(out_root),
                           concatenate_data=False)
    _write_split_ranges(Path(out_root), episodes)
    return [{"episode_index": i, **m} for i, m in enumerate(episodes)]


def _write_split_ranges(root: Path, episodes: list[dict]) -> None:
    """``info.json`` ``splits``: train episodes come first, so each split is one "start:end" range."""
    splits = [e["split"] for e in episodes]
    n_train = splits.count("train")
    if splits != ["train"] * n_train + ["val"] * (len(splits) - n_train):
        raise AssertionError("merged episodes are not ordered train then val")
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["splits"] = {"train": f"0:{n_train}", **({"val": f"{n_train}:{len(splits)}"} if len(splits) > n_train else {})}
    atomic_write_json(info_path, info)
