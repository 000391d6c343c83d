"""Record and replay a glove stream.

File format (``.tcglove``): the 8-byte header ``b"TCGREC1\\n"``, then one record per datagram:
``<d`` receive time (s since the recording started) + ``<H`` length + the datagram bytes exactly as they
arrived (protocol v1, 132 bytes for a good one). Replaying goes through the same strict parser as a
live glove, so a damaged record is dropped and counted, never replayed.
"""
from __future__ import annotations

import struct
import time
from pathlib import Path

from .glove_protocol import GloveFrame, GloveStream, encode_frame

HEADER = b"TCGREC1\n"
_RECORD = struct.Struct("<dH")
MAX_RECORD = 4096


class GloveRecorder:
    """Append frames (or raw datagrams) with their time; ``with GloveRecorder(path) as rec: rec.write(f)``."""

    def __init__(self, path: str | Path, clock=time.monotonic):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = self.path.open("wb")
        self.file.write(HEADER)
        self.clock = clock
        self.t0 = clock()
        self.n = 0

    def write_raw(self, data: bytes, t: float | None = None) -> None:
        if len(data) > MAX_RECORD:
            raise ValueError(f"record of {len(data)} bytes exceeds {MAX_RECORD}")
        t = self.clock() - self.t0 if t is None else t
        self.file.write(_RECORD.pack(float(t), len(data)) + data)
        self.n += 1

    def write(self, frame: GloveFrame, t: float | None = None) -> None:
        self.write_raw(encode_frame(frame), t)

    def close(self) -> None:
        self.file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_records(path: str | Path) -> list[tuple[float, bytes]]:
    """(time, datagram) pairs; a truncated tail is ignored. Raises ValueError on a wrong header."""
    data = Path(path).read_bytes()
    if not data.startswith(HEADER):
        raise ValueError(f"{path}: not a glove recording (header {data[:8]!r}, expected {HEADER!r})")
    out, pos = [], len(HEADER)
    while pos + _RECORD.size <= len(data):
        t, n = _RECORD.unpack_from(data, pos)
        pos += _RECORD.size
        if pos + n > len(data):
            break
        out.append((t, data[pos:pos + n]))
        pos += n
    return out


class GloveReplay:
    """Frames of a recording by time: ``frame_at(t)`` is the newest valid frame received at or before t."""

    def __init__(self, path: str | Path, loop: bool = False):
        self.stream = GloveStream()
        self.frames: list[tuple[float, GloveFrame]] = []
        for t, raw in read_records(path):
            frame = self.stream.feed(raw)
            if frame is not None:
                self.frames.append((t, frame))
        self.loop = loop
        self.duration = self.frames[-1][0] if self.frames else 0.0
        self._cursor = 0

    def __len__(self) -> int:
        return len(self.frames)

    def frame_at(self, t: float) -> GloveFrame | None:
        if not self.frames:
            return None
        if self.loop and self.duration > 0:
            t = t % (self.duration + 1e-9)
        if t < self.frames[0][0]:
            return None
        lo, hi = 0, len(self.frames) - 1
        while lo < hi:  # last index with time <= t
            mid = (lo + hi + 1) // 2
            if self.frames[mid][0] <= t:
                lo = mid
            else:
                hi = mid - 1
        return self.frames[lo][1]

    def send_realtime(self, sender, speed: float = 1.0, sleep=time.sleep, clock=time.monotonic) -> int:
        """Re-send the good frames over UDP at their recorded pace (``sender``: GloveUDPSender)."""
        start = clock()
        for t, frame in self.frames:
            wait = start + t / speed - clock()
            if wait > 0:
                sleep(wait)
            sender.send_frame(frame)
        return len(self.frames)
