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

from ..core.dataset_schema import FPS, SPLITS, make_frame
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


@contextlib.contextmanager
def lean_lerobot_writer(features: dict):
    """LeRobot's own episode writer without the work that changes nothing in what it writes: no progress
    bars, no image embedding without images, no content fingerprints, no dictionary pages for the
    cloud. The written values, schema and stats are LeRobot's (tests/test_collect.py checks it)."""
    with (_quiet_datasets(), _no_image_embedding_without_images(features), _no_content_fingerprints(),
          _plain_encoded_nested_columns(), _stats_json_written_once(), _one_cumsum_per_histogram()):
        yield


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


def dictionary_columns(schema) -> list[str]:
    """Columns worth dictionary-encoding in parquet: the scalar ones. For the (1300, 3) float cloud a
    dictionary page only fills up and falls back to plain encoding; writing it plain from the start
    halves the write time and gives a slightly smaller file (same values)."""
    return [f.name for f in schema if not _is_nested(f.type)]


class _ModuleWith:
    """A module as a LeRobot module sees it through its import name, with some attributes replaced."""

    def __init__(self, module, **replaced):
        self._module, self._replaced = module, replaced

    def __getattr__(self, name):
        return self._replaced[name] if name in self._replaced else getattr(self._module, name)


@contextlib.contextmanager
def _plain_encoded_nested_columns():
    """LeRobot 0.6.1's episode writer opens its ``pq.ParquetWriter`` with ``use_dictionary=True`` for all
    columns; while a shard is written it gets ``dictionary_columns(schema)`` instead."""
    import pyarrow.parquet as pq
    from lerobot.datasets import dataset_writer

    def parquet_writer(where, schema, *args, use_dictionary=True, **kwargs):
        if use_dictionary is True:
            use_dictionary = dictionary_columns(schema)
        return pq.ParquetWriter(where, schema, *args, use_dictionary=use_dictionary, **kwargs)

    original = dataset_writer.pq
    dataset_writer.pq = _ModuleWith(pq, ParquetWriter=parquet_writer)
    try:
        yield
    finally:
        dataset_writer.pq = original


@contextlib.contextmanager
def _stats_json_written_once():
    """LeRobot 0.6.1 rewrites ``meta/stats.json`` (the running aggregate, ~40,000 numbers with a cloud
    feature) after every episode; while a shard is written only the last version per dataset is written,
    when the block ends (a shard folder becomes visible only after that, so nothing reads the others)."""
    from lerobot.datasets import dataset_metadata

    original = dataset_metadata.write_stats
    latest: dict[str, tuple] = {}
    dataset_metadata.write_stats = lambda stats, root: latest.__setitem__(str(root), (stats, root))
    try:
        yield
    finally:
        dataset_metadata.write_stats = original
        for stats, root in latest.values():
            original(stats, root)


@contextlib.contextmanager
def _one_cumsum_per_histogram():
    """LeRobot 0.6.1's ``RunningQuantileStats`` recomputes the cumulative sum of each 5000-bin histogram
    for every quantile (5x); here it is computed once per histogram and each quantile read from it by
    LeRobot's own interpolation, on the same arrays: the same numbers."""
    from lerobot.datasets.compute_stats import RunningQuantileStats

    original = RunningQuantileStats._compute_quantiles

    def compute_quantiles(self) -> list[np.ndarray]:
        cumsums = [np.cumsum(hist) for hist in self._histograms]
        return [np.array([_quantile_from_cumsum(c, edges, q * self._count)
                          for c, edges in zip(cumsums, self._bin_edges, strict=True)])
                for q in self._quantile_list]

    RunningQuantileStats._compute_quantiles = compute_quantiles
    try:
        yield
    finally:
        RunningQuantileStats._compute_quantiles = original


def _quantile_from_cumsum(cumsum: np.ndarray, edges: np.ndarray, target_count: float):
    """``RunningQuantileStats._compute_single_quantile`` given the histogram's cumulative sum."""
    idx = np.searchsorted(cumsum, target_count)
    if idx == 0:
        return edges[0]
    if idx >= len(cumsum):
        return edges[-1]
    count_before = cumsum[idx - 1]
    count_in_bin = cumsum[idx] - count_before
    if count_in_bin == 0:
        return edges[idx]
    fraction = (target_count - count_before) / count_in_bin
    return edges[idx] + fraction * (edges[idx + 1] - edges[idx])


@contextlib.contextmanager
def _no_content_fingerprints():
    """``save_episode`` builds a ``datasets.Dataset`` per episode only to write it as parquet; its
    constructor fingerprints the table by pickling every cell (dill), ~25% of ``save_episode`` with a
    (1300, 3) cloud per frame. The fingerprint names cache files of later transforms (none here) and is
    not written to the parquet; while a shard is written it is a random one, what ``datasets`` itself
    uses when a table cannot be hashed."""
    from datasets import arrow_dataset, fingerprint

    original = arrow_dataset.generate_fingerprint
    arrow_dataset.generate_fingerprint = lambda dataset: fingerprint.generate_random_fingerprint()
    try:
        yield
    finally:
        arrow_dataset.generate_fingerprint = original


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


_ARROW_SOURCE = "telecatch_arrow_source"  # df.attrs key: which read table a data frame came from


def _is_nested(typ) -> bool:
    import pyarrow as pa

    return (pa.types.is_list(typ) or pa.types.is_fixed_size_list(typ) or pa.types.is_large_list(typ)
            or isinstance(typ, pa.ExtensionType))


def _read_data_file(path, tables: dict):
    """A shard's data file as LeRobot's merge sees it: a pandas frame of the scalar columns only (the ones
    it re-indexes). The whole arrow table waits in ``tables`` under the token in ``df.attrs`` (a string:
    pandas deep-copies ``attrs`` on every column access)."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    nested = [f.name for f in table.schema if _is_nested(f.type)]
    df = table.drop_columns(nested).to_pandas()
    token = str(path)
    tables[token] = table
    df.attrs[_ARROW_SOURCE] = token
    return df


def _table_from_source(df, table):
    """``table`` with the (re-indexed) scalar columns of ``df`` put back, same schema."""
    import pyarrow as pa

    if len(df) != table.num_rows or set(df.columns) - set(table.column_names):
        raise RuntimeError("LeRobot's merge changed the rows or columns of a data file; the arrow-native "
                           "merge of telecatch shards cannot follow (LeRobot version?)")
    for name in df.columns:
        i = table.schema.get_field_index(name)
        field = table.schema.field(i)
        table = table.set_column(i, field, pa.array(df[name].to_numpy(), type=field.type))
    return table


def write_one_row_group_per_episode(table, path: Path) -> None:
    """LeRobot's data-file layout (``io_utils.write_table_one_row_group_per_episode``: snappy, one row
    group per episode, in order) with dictionary pages only for ``dictionary_columns``."""
    import pyarrow.parquet as pq

    episode_index = table.column("episode_index").to_numpy()
    starts = np.flatnonzero(np.diff(episode_index)) + 1
    bounds = zip(np.concatenate(([0], starts)), np.concatenate((starts, [len(episode_index)])))
    with pq.ParquetWriter(str(path), table.schema, compression="snappy",
                          use_dictionary=dictionary_columns(table.schema)) as writer:
        for start, stop in bounds:
            writer.write_table(table.slice(int(start), int(stop - start)))


@contextlib.contextmanager
def _arrow_native_data_files():
    """LeRobot 0.6.1's ``aggregate_datasets`` reads each data file with ``pd.read_parquet``, re-indexes
    ``episode_index`` / ``index`` / ``task_index`` and writes it back with ``pa.Table.from_pandas``, which
    cannot convert an Array2D column (our (1300, 3) cloud: "Did not pass numpy.dtype object"), and the
    nested column's round trip through pandas object arrays was most of the merge's time. While merging,
    a *data* file is read as arrow with only its scalar columns handed to pandas, and the writer puts them
    back into the file's own arrow table. LeRobot's code does everything else (metadata, indices, paths)."""
    import pandas
    from lerobot.datasets import aggregate

    tables: dict = {}  # token -> the arrow table of a data file read, until it is written

    def read_parquet(path, *args, **kwargs):  # ``aggregate``'s view of pandas: data files read as above
        if args or kwargs or Path(path).parent.parent.name != "data":
            return pandas.read_parquet(path, *args, **kwargs)
        return _read_data_file(path, tables)

    original_writer, original_pd = aggregate.to_parquet_one_row_group_per_episode, aggregate.pd

    def writer(df, path):
        if df.attrs.get(_ARROW_SOURCE) not in tables:
            return original_writer(df, path)
        table = _table_from_source(df, tables.pop(df.attrs[_ARROW_SOURCE]))
        write_one_row_group_per_episode(table, Path(path))

    aggregate.to_parquet_one_row_group_per_episode, aggregate.pd = writer, _ModuleWith(pandas, read_parquet=read_parquet)
    try:
        yield
    finally:
        aggregate.to_parquet_one_row_group_per_episode, aggregate.pd = original_writer, original_pd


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
    with _arrow_native_data_files():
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
