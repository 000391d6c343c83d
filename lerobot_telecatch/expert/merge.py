"""Merge of ``telecatch collect``'s shards into one LeRobotDataset, with LeRobot's ``aggregate_datasets``.

The merged data files are written the way LeRobot writes them (one row group per episode, in order)
with a compact encoding: zstd (pyarrow's default level) instead of snappy, and the byte-stream-split
encoding for the nested float columns (each value's bytes in separate streams, so the slowly varying high
bytes and the zero low bytes of the grid cloud compress: ``core.dataset_schema``), dictionary pages for
the scalar ones. Measured on a collected dataset (600 frames, 2 objects): 4.8 KB per frame, against 8.2 KB
for the same grid cloud with LeRobot's snappy / plain and 16.1 KB before the grid. Every parquet reader
(LeRobot, ``datasets``, pyarrow, pandas) reads it.
"""
from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np

from .journal import atomic_write_json
from .lean_writer import ModuleWith, dictionary_columns, is_nested

_ARROW_SOURCE = "telecatch_arrow_source"  # df.attrs key: which read table a data frame came from
DATA_FILE_COMPRESSION = "zstd"


def float_leaf_paths(schema) -> list[str]:
    """Parquet leaf paths of the nested float columns (``observation.point_cloud.list.element.list.element``
    for the (1300, 3) cloud): where parquet takes per-column encodings."""
    import pyarrow as pa

    paths = []
    for field in schema:
        path, typ = field.name, field.type
        if not is_nested(typ):
            continue
        while True:
            typ = typ.storage_type if isinstance(typ, pa.ExtensionType) else typ
            if not (pa.types.is_list(typ) or pa.types.is_fixed_size_list(typ) or pa.types.is_large_list(typ)):
                break
            path, typ = f"{path}.list.element", typ.value_type
        if pa.types.is_floating(typ):
            paths.append(path)
    return paths


def data_file_options(schema) -> dict:
    """``pq.ParquetWriter`` options of a merged data file (see the module doc)."""
    return {"compression": DATA_FILE_COMPRESSION, "use_dictionary": dictionary_columns(schema),
            "use_byte_stream_split": float_leaf_paths(schema) or False}


def write_one_row_group_per_episode(table, path: Path) -> None:
    """LeRobot's data-file layout (``io_utils.write_table_one_row_group_per_episode``: one row group per
    episode, in order) with ``data_file_options``."""
    import pyarrow.parquet as pq

    episode_index = table.column("episode_index").to_numpy()
    starts = np.flatnonzero(np.diff(episode_index)) + 1
    bounds = zip(np.concatenate(([0], starts)), np.concatenate((starts, [len(episode_index)])))
    with pq.ParquetWriter(str(path), table.schema, **data_file_options(table.schema)) as writer:
        for start, stop in bounds:
            writer.write_table(table.slice(int(start), int(stop - start)))


def _read_data_file(path, tables: dict):
    """A shard's data file as LeRobot's merge sees it: a pandas frame of the scalar columns only (the ones
    it re-indexes). The whole arrow table waits in ``tables`` under the token in ``df.attrs`` (a string:
    pandas deep-copies ``attrs`` on every column access)."""
    from .parquet_read import read_table

    table = read_table(path)
    nested = [f.name for f in table.schema if is_nested(f.type)]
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


@contextlib.contextmanager
def _arrow_native_data_files():
    """LeRobot 0.6.1's ``aggregate_datasets`` reads each data file with ``pd.read_parquet``, re-indexes
    ``episode_index`` / ``index`` / ``task_index`` and writes it back with ``pa.Table.from_pandas``, which
    cannot convert an Array2D column (our (1300, 3) cloud: "Did not pass numpy.dtype object"), and the
    nested column's round trip through pandas object arrays was most of the merge's time. While merging,
    a *data* file is read as arrow with only its scalar columns handed to pandas, and the writer puts them
    back into the file's own arrow table. LeRobot's code does everything else (metadata, indices, paths).
    It is needed on any LeRobot version (LeRobot's merge cannot write the cloud), and checks its one
    assumption (rows and columns unchanged) on every file."""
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

    aggregate.to_parquet_one_row_group_per_episode = writer
    aggregate.pd = ModuleWith(pandas, read_parquet=read_parquet)
    try:
        yield
    finally:
        aggregate.to_parquet_one_row_group_per_episode, aggregate.pd = original_writer, original_pd


def merge_datasets(repo_ids: list[str], roots: list[Path], repo_id: str, out_root: Path) -> None:
    """LeRobot's ``aggregate_datasets`` of finalized datasets (in this order) into ``out_root``."""
    from lerobot.datasets.aggregate import aggregate_datasets

    with _arrow_native_data_files():
        aggregate_datasets(repo_ids=repo_ids, aggr_repo_id=repo_id, roots=roots, aggr_root=Path(out_root),
                           concatenate_data=False)


def write_split_ranges(root: Path, episodes: list[dict]) -> None:
    """``info.json`` ``splits``: train episodes come first, so each split is one "start:end" range."""
    splits = [e["split"] for e in episodes]
    n_train = splits.count("train")
    if splits != ["train"] * n_train + ["val"] * (len(splits) - n_train):
        raise AssertionError("merged episodes are not ordered train then val")
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["splits"] = {"train": f"0:{n_train}", **({"val": f"{n_train}:{len(splits)}"} if len(splits) > n_train else {})}
    atomic_write_json(info_path, info)
