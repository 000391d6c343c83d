"""Fast random access for LeRobotDatasets of the Tele-Catch schema (the 1300 x 3 point cloud).

LeRobot 0.6.1's ``DatasetReader.get_item`` builds every item through the Hugging Face ``datasets``
formatting path: the base row is converted value by value (``torch.tensor`` of nested Python lists),
and each ``delta_timestamps`` key is queried again through ``hf_dataset[key][indices]``. With a
(1300, 3) cloud column that costs ~60-80 ms per item, which dominates CPU training.

This module replaces that path with a gather from NumPy views of the memory-mapped Arrow buffers: the
same keys, dtypes, shapes and values (tested bit-exact against the original), ~100x faster. It is used
only where it is tested equal:

- LeRobot 0.6.1 (``core.lerobot_version``); on any other version it is not installed and one warning
  says so;
- datasets whose features are exactly the schema of ``core.dataset_schema`` (``matches_schema``: float32,
  int64 and bool columns, whose items LeRobot also gives in the stored dtype), without videos, images,
  language columns or image transforms; any other dataset reads through LeRobot's own code;
- unless switched off: ``LEROBOT_TELECATCH_FAST_READER=0`` (read each time a dataset is first indexed,
  so it also reaches DataLoader workers).

It is installed when ``lerobot_telecatch.policies`` is imported, which LeRobot's plugin discovery does
in every ``lerobot-*`` CLI (through ``lerobot_telecatch.plugins``), so ``lerobot-train`` on our datasets is
fast with no flag.
"""
from __future__ import annotations

import functools
import logging
import os
import weakref
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import torch

from ..core.lerobot_version import patch_allowed

_log = logging.getLogger(__name__)

ENV_FLAG = "LEROBOT_TELECATCH_FAST_READER"  # "0" (or false / off / no): LeRobot's own reader for every dataset
PATCH_NAME = "the fast dataset reader"


# ---------------------------------------------------------------------------------------------------
# Columns as NumPy views of the Arrow buffers
# ---------------------------------------------------------------------------------------------------
def _chunk_to_numpy(chunk: pa.Array, shape: tuple[int, ...]) -> np.ndarray:
    """One Arrow chunk -> (len(chunk), *shape) array; zero-copy for float/int lists (bools are copied)."""
    arr = chunk.storage if isinstance(chunk, pa.ExtensionArray) else chunk
    if arr.null_count:
        raise ValueError("null values")
    while pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type) or pa.types.is_large_list(arr.type):
        arr = arr.flatten()  # respects slice offsets
    if not (pa.types.is_integer(arr.type) or pa.types.is_floating(arr.type) or pa.types.is_boolean(arr.type)):
        raise TypeError(f"non-numeric column type {arr.type}")
    values = arr.to_numpy(zero_copy_only=False)
    n_expected = len(chunk) * int(np.prod(shape, dtype=np.int64))
    if values.size != n_expected:
        raise ValueError("ragged column")
    return values.reshape((len(chunk), *shape))


@dataclass
class _Column:
    chunks: list[np.ndarray]   # each (n_rows_chunk, *shape)
    starts: np.ndarray         # (n_chunks + 1,) first row of each chunk, then total rows

    def take(self, rows: np.ndarray, ascending: bool = False) -> np.ndarray:
        """Rows (relative indices, any order; ``ascending``: known sorted) -> (len(rows), *shape) copy."""
        c = self.starts.searchsorted(rows, side="right") - 1  # (the method: numpy's wrapper costs ~2 us a call)
        if (c[0] == c[-1]) if ascending else (c.min() == c.max()):
            return self.chunks[c[0]][rows - self.starts[c[0]]]
        return np.stack([self.chunks[ci][r - self.starts[ci]] for ci, r in zip(c, rows, strict=True)])

    def row(self, r: int) -> np.ndarray:
        ci = int(self.starts.searchsorted(r, side="right")) - 1
        return self.chunks[ci][r - self.starts[ci]]


def _row_shape(arrow_type: pa.DataType) -> tuple[int, ...]:
    """Per-row shape of a column from its Arrow / HF type (scalar -> ())."""
    ext_shape = getattr(arrow_type, "shape", None)  # datasets' Array2D/3D extension types
    if ext_shape is not None:
        return tuple(int(s) for s in ext_shape)
    shape = []
    t = arrow_type
    while pa.types.is_fixed_size_list(t):
        shape.append(t.list_size)
        t = t.value_type
    if pa.types.is_list(t) or pa.types.is_large_list(t):
        raise TypeError("variable-length list column")
    return tuple(shape)


def _build_columns(table) -> dict[str, _Column]:
    columns = {}
    for name in table.column_names:
        chunked = table.column(name)
        shape = _row_shape(chunked.type)
        chunks = [_chunk_to_numpy(ch, shape) for ch in chunked.chunks if len(ch) > 0]
        lengths = [len(ch) for ch in chunks]
        starts = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        columns[name] = _Column(chunks=chunks, starts=starts)
    return columns


# ---------------------------------------------------------------------------------------------------
# The per-reader fast state
# ---------------------------------------------------------------------------------------------------
@dataclass
class _FastState:
    hf_dataset: object            # the hf_dataset the columns were built from (rebuilt if it changes)
    columns: dict[str, _Column]
    ep_from: np.ndarray           # (n_episodes_total,) absolute first frame of each episode
    ep_to: np.ndarray             # (n_episodes_total,) absolute end (exclusive)
    abs_to_rel: np.ndarray | None  # absolute index -> relative row (-1 absent); None = identity
    delta_indices: dict[str, np.ndarray] | None
    shared_starts: np.ndarray | None = None  # the chunk starts when every column has the same (the usual case)
    task_names: list | None = None           # ``meta.tasks.iloc[i].name`` for every task index i
    ascending_deltas: bool = False           # every key's delta indices sorted (LeRobot's are)


_STATES: "weakref.WeakKeyDictionary[object, _FastState | None]" = weakref.WeakKeyDictionary()


def switched_off() -> bool:
    return os.environ.get(ENV_FLAG, "").strip().lower() in ("0", "false", "off", "no")


def _eligible(reader) -> bool:
    if switched_off():
        return False
    meta = reader._meta
    if meta.video_keys or meta.camera_keys or reader._image_transforms is not None:
        return False
    if getattr(meta, "has_language_columns", False) or reader._image_depth_units:
        return False
    if reader.hf_dataset is None or getattr(reader.hf_dataset, "_indices", None) is not None:
        return False
    from ..core.dataset_schema import matches_schema  # (imports the env, which imports this plugin)

    return matches_schema(meta.features)


def _build_state(reader) -> _FastState | None:
    if not _eligible(reader):
        return None
    try:
        columns = _build_columns(reader.hf_dataset.data)
    except (TypeError, ValueError, pa.ArrowException) as err:
        _log.info("telecatch fast reader not used for %s: %s", reader.root, err)
        return None
    episodes = reader._meta.episodes
    ep_index = np.asarray(episodes["episode_index"], dtype=np.int64)
    ep_from = np.zeros(int(ep_index.max()) + 1, dtype=np.int64)
    ep_to = np.zeros_like(ep_from)
    ep_from[ep_index] = np.asarray(episodes["dataset_from_index"], dtype=np.int64)
    ep_to[ep_index] = np.asarray(episodes["dataset_to_index"], dtype=np.int64)
    abs_to_rel = None
    if reader._absolute_to_relative_idx is not None:
        abs_idx = columns["index"].take(np.arange(columns["index"].starts[-1]))
        abs_to_rel = np.full(int(ep_to.max()) + 1, -1, dtype=np.int64)
        abs_to_rel[abs_idx] = np.arange(len(abs_idx))
    delta = None
    if reader.delta_indices is not None:
        delta = {k: np.asarray(v, dtype=np.int64) for k, v in reader.delta_indices.items()}
    starts = [col.starts for col in columns.values()]
    shared = starts[0] if all(np.array_equal(starts[0], st) for st in starts[1:]) else None
    ascending = delta is not None and all(bool(np.all(np.diff(d) >= 0)) for d in delta.values())
    tasks = reader._meta.tasks
    return _FastState(reader.hf_dataset, columns, ep_from, ep_to, abs_to_rel, delta, shared,
                      [tasks.iloc[i].name for i in range(len(tasks))], ascending)


def _state_for(reader) -> _FastState | None:
    state = _STATES.get(reader, False)
    if state is False or (state is not None and state.hf_dataset is not reader.hf_dataset):
        state = _build_state(reader)
        _STATES[reader] = state
    return state


def _tensor(value: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.array(value, copy=True))


def fast_get_item(reader, state: _FastState, idx: int) -> dict:
    """Same result as ``DatasetReader.get_item(idx)`` for an eligible dataset."""
    idx = int(idx)
    n_rows = int(state.columns["index"].starts[-1])
    if idx < 0:
        idx += n_rows
    if not 0 <= idx < n_rows:
        raise IndexError(f"index {idx} out of range for a dataset of {n_rows} frames")
    replaced = state.delta_indices or {}  # delta keys: their base row is replaced below (kept in place: None)
    if state.shared_starts is not None:  # one chunk lookup for every column
        ci = int(state.shared_starts.searchsorted(idx, side="right")) - 1
        k = idx - int(state.shared_starts[ci])
        item = {name: None if name in replaced else _tensor(col.chunks[ci][k])
                for name, col in state.columns.items()}
    else:
        item = {name: None if name in replaced else _tensor(col.row(idx)) for name, col in state.columns.items()}
    if state.delta_indices is not None:
        abs_idx = int(item["index"])
        ep_idx = int(item["episode_index"])
        ep_start, ep_end = int(state.ep_from[ep_idx]), int(state.ep_to[ep_idx])
        padding, queried = {}, {}
        for key, deltas in state.delta_indices.items():
            wanted = abs_idx + deltas
            padding[f"{key}_is_pad"] = torch.from_numpy((wanted < ep_start) | (wanted >= ep_end))
            rows = np.minimum(np.maximum(wanted, ep_start), ep_end - 1)  # np.clip, without its ~5 us of checks
            if state.abs_to_rel is not None:
                rows = state.abs_to_rel[rows]  # (an eligible dataset has no video keys: every key is a column)
            queried[key] = torch.from_numpy(state.columns[key].take(rows, ascending=state.ascending_deltas))
        item = {**item, **padding}
        item.update(queried)
    item["task"] = state.task_names[int(item["task_index"])]
    return item


# ---------------------------------------------------------------------------------------------------
# Installation on LeRobot's DatasetReader
# ---------------------------------------------------------------------------------------------------
def install() -> bool:
    """Route ``DatasetReader.get_item`` through the fast path for eligible datasets (idempotent). Nothing
    is patched when switched off (``LEROBOT_TELECATCH_FAST_READER=0``) or on an untested LeRobot version
    (one warning). Returns True when it patched now."""
    from lerobot.datasets.dataset_reader import DatasetReader

    original = DatasetReader.get_item
    if getattr(original, "_telecatch_fast", False) or switched_off() or not patch_allowed(PATCH_NAME):
        return False

    @functools.wraps(original)
    def get_item(self, idx):
        state = _state_for(self)
        if state is None:
            return original(self, idx)
        return fast_get_item(self, state, idx)

    get_item._telecatch_fast = True
    get_item._telecatch_original = original
    DatasetReader.get_item = get_item
    DatasetReader.__reduce_ex__ = _reader_reduce_ex
    return True


def _rebuild_reader(cls, state: dict):
    """Unpickling a DatasetReader (e.g. in a ``spawn`` DataLoader worker, LeRobot's default) imports
    this module, so the worker gets the fast path too without importing the plugin itself."""
    install()
    reader = cls.__new__(cls)
    reader.__dict__.update(state)
    return reader


def _reader_reduce_ex(self, protocol):
    return (_rebuild_reader, (type(self), self.__dict__.copy()))


def uninstall() -> None:
    from lerobot.datasets.dataset_reader import DatasetReader

    current = DatasetReader.get_item
    if getattr(current, "_telecatch_fast", False):
        DatasetReader.get_item = current._telecatch_original
        if DatasetReader.__dict__.get("__reduce_ex__") is _reader_reduce_ex:
            del DatasetReader.__reduce_ex__


def is_installed() -> bool:
    from lerobot.datasets.dataset_reader import DatasetReader

    return bool(getattr(DatasetReader.get_item, "_telecatch_fast", False))


def original_get_item(reader, idx) -> dict:
    """LeRobot's own ``get_item`` (for comparisons), whether or not the fast path is installed."""
    from lerobot.datasets.dataset_reader import DatasetReader

    fn = DatasetReader.get_item
    fn = getattr(fn, "_telecatch_original", fn)
    return fn(reader, idx)
