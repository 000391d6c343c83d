"""LeRobot 0.6.1's episode writer without the work that changes nothing in what it writes.

Six scoped patches, active only inside ``with lean_lerobot_writer(features):`` (the collector's shard
writer) and undone on exit: no progress bars, no image embedding without images, no content
fingerprints, no dictionary pages for the cloud, ``stats.json`` written once per dataset, one cumulative
sum per histogram. Measured reason: together they made ``save_episode`` ~2.5x faster with a (1300, 3)
cloud per frame (BENCHMARKS.md, collector). The written tables, schema and stats are LeRobot's
(``tests/test_collect.py`` compares them with LeRobot's plain writer). They patch LeRobot 0.6.1's
internals, so on any other LeRobot version none is applied: LeRobot's plain writer runs, with one warning.
"""
from __future__ import annotations

import contextlib

import numpy as np

from ..core.lerobot_version import patch_allowed

PATCH_NAME = "the collector's lean LeRobot writer"


@contextlib.contextmanager
def lean_lerobot_writer(features: dict):
    """LeRobot's own episode writer without its no-op costs (see the module doc); LeRobot's plain writer on
    an untested LeRobot version."""
    if not patch_allowed(PATCH_NAME):
        yield
        return
    with (_quiet_datasets(), _no_image_embedding_without_images(features), _no_content_fingerprints(),
          _plain_encoded_nested_columns(), _stats_json_written_once(), _one_cumsum_per_histogram()):
        yield


def is_nested(typ) -> bool:
    """An Arrow list / fixed-size list / extension (``datasets`` ArrayND) column type."""
    import pyarrow as pa

    return (pa.types.is_list(typ) or pa.types.is_fixed_size_list(typ) or pa.types.is_large_list(typ)
            or isinstance(typ, pa.ExtensionType))


def dictionary_columns(schema) -> list[str]:
    """Columns worth dictionary-encoding in parquet: the scalar ones. For the (1300, 3) cloud a
    dictionary page only fills up and falls back to plain encoding; writing it plain from the start
    halves the write time and gives a slightly smaller file (same values)."""
    return [f.name for f in schema if not is_nested(f.type)]


class ModuleWith:
    """A module as a LeRobot module sees it through its import name, with some attributes replaced."""

    def __init__(self, module, **replaced):
        self._module, self._replaced = module, replaced

    def __getattr__(self, name):
        return self._replaced[name] if name in self._replaced else getattr(self._module, name)


@contextlib.contextmanager
def _replaced(owner, name: str, value):
    """``owner.name = value`` inside the block; the original restored on exit."""
    original = getattr(owner, name)
    setattr(owner, name, value)
    try:
        yield original
    finally:
        setattr(owner, name, original)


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
    if has_media or getattr(dataset_writer, "embed_images", None) is None:
        yield
        return
    with _replaced(dataset_writer, "embed_images", lambda dataset: dataset):
        yield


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

    with _replaced(dataset_writer, "pq", ModuleWith(pq, ParquetWriter=parquet_writer)):
        yield


@contextlib.contextmanager
def _stats_json_written_once():
    """LeRobot 0.6.1 rewrites ``meta/stats.json`` (the running aggregate, ~40,000 numbers with a cloud
    feature) after every episode; while a shard is written only the last version per dataset is written,
    when the block ends (a shard folder becomes visible only after that, so nothing reads the others)."""
    from lerobot.datasets import dataset_metadata

    latest: dict[str, tuple] = {}
    with _replaced(dataset_metadata, "write_stats",
                   lambda stats, root: latest.__setitem__(str(root), (stats, root))) as original:
        yield
    for stats, root in latest.values():
        original(stats, root)


@contextlib.contextmanager
def _one_cumsum_per_histogram():
    """LeRobot 0.6.1's ``RunningQuantileStats`` recomputes the cumulative sum of each 5000-bin histogram
    for every quantile (5x); here it is computed once per histogram and each quantile read from it by
    LeRobot's own interpolation, on the same arrays: the same numbers."""
    from lerobot.datasets.compute_stats import RunningQuantileStats

    def compute_quantiles(self) -> list[np.ndarray]:
        cumsums = [np.cumsum(hist) for hist in self._histograms]
        return [np.array([_quantile_from_cumsum(c, edges, q * self._count)
                          for c, edges in zip(cumsums, self._bin_edges, strict=True)])
                for q in self._quantile_list]

    with _replaced(RunningQuantileStats, "_compute_quantiles", compute_quantiles):
        yield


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

    with _replaced(arrow_dataset, "generate_fingerprint", lambda dataset: fingerprint.generate_random_fingerprint()):
        yield
