"""Crash-safe per-episode journal of the collector: one ``.npz`` per finished episode slot.

Each record is written to a temporary name in the same folder, flushed and fsync'ed, then renamed over
its final name with ``os.replace`` (atomic on POSIX) and the folder fsync'ed. So after a SIGKILL a
record is either complete or absent; a killed run loses at most the episode being rolled out.

A record holds the episode's frame arrays (``FRAME_KEYS``; absent when no attempt of the slot passed
Q(tau)) and a JSON ``meta`` dict (object, slot, seed, attempts with their Q(tau) verdicts, ...).
"""
from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

FRAME_KEYS = ("state", "environment_state", "point_cloud", "action", "reward", "success", "done")
TMP_PREFIX = ".tmp-"


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see either the old file, nothing, or all of it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{TMP_PREFIX}{path.name}.{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def atomic_write_json(path: Path, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def write_record(path: Path, meta: dict, frames: dict[str, np.ndarray] | None) -> None:
    """Journal one episode slot atomically (``frames=None`` for a slot whose attempts all failed Q)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{TMP_PREFIX}{path.name}.{os.getpid()}")
    arrays = {"meta": np.array(json.dumps(meta, sort_keys=True))}
    if frames is not None:
        missing = [k for k in FRAME_KEYS if k not in frames]
        if missing:
            raise KeyError(f"episode frames miss {missing}")
        arrays.update({k: np.ascontiguousarray(frames[k]) for k in FRAME_KEYS})
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def read_record(path: Path) -> tuple[dict, dict[str, np.ndarray] | None]:
    """(meta, frames or None) of a journal record."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        frames = {k: z[k] for k in FRAME_KEYS} if FRAME_KEYS[0] in z.files else None
    return meta, frames


def is_readable(path: Path) -> bool:
    try:
        with zipfile.ZipFile(path) as zf:
            return zf.testzip() is None and "meta.npy" in zf.namelist()
    except (OSError, zipfile.BadZipFile):
        return False


def remove_temporaries(folder: Path) -> int:
    """Delete leftovers of writes interrupted before their rename; returns how many."""
    folder = Path(folder)
    if not folder.exists():
        return 0
    n = 0
    for p in folder.glob(f"{TMP_PREFIX}*"):
        p.unlink(missing_ok=True)
        n += 1
    return n
