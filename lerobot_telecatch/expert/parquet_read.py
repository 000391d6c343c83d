"""Reading a parquet file on the calling thread, so that no arrow worker outlives the read.

``pq.read_table`` goes through arrow's dataset scanner: it reads ahead on arrow's CPU thread pool, and the
scanner's last reference to the file reader (whose schema holds the Python-registered extension types of
a LeRobot dataset, HF ``datasets``' ``Array2D`` among them) may be dropped on a pool thread later. When that
happens while the interpreter is finalising, the worker's ``PyGILState_Ensure`` ends the thread inside a
``noexcept`` destructor and the process aborts with "terminate called without an active exception" (exit
-6) after it has done its work. Measured here: 1 of 40 and 1 of 3 ``telecatch check-actions`` runs (core
dump: ``arrow::py::OwnedRefNoGIL::~OwnedRefNoGIL`` <- ``FileReaderImpl::~FileReaderImpl`` <-
``SerialReadaheadGenerator`` on a ``ThreadPool`` worker); apache/arrow#34314 reports the same trace.

``read_table`` here opens a ``ParquetFile`` and reads it with ``use_threads=False`` (no pre-buffering): the
columns are decoded on the calling thread and the reader is closed there, so nothing is left for a pool
thread to release. Same table as ``pq.read_table`` (tested).
"""
from __future__ import annotations

from pathlib import Path


def read_table(path: str | Path, columns: list[str] | None = None):
    """The ``pyarrow.Table`` of ``path`` (``columns`` only, when given), read on this thread."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(str(path)) as reader:
        return reader.read(columns=columns, use_threads=False)


__all__ = ["read_table"]
