"""Glove datagram schema, version 1 (``docs/glove_protocol.md`` is the human-readable copy).

One UDP datagram = one glove frame, exactly ``PACKET_SIZE`` = 132 bytes, little-endian:

  offset  size  type        field
  0       4     4s          magic b"TCGL"
  4       1     u8          version (= 1)
  5       1     u8          hand side: 0 right, 1 left
  6       2     u16         flags: bit 0 = wrist pose present; other bits reserved (must be 0)
  8       4     u32         sequence number (increments by 1 per frame, wraps at 2^32)
  12      8     f64         timestamp, seconds, sender clock (monotonic; only differences are used)
  20      80    20 x f32    finger joint angles, rad, order ``retarget.HUMAN_JOINTS``
  100     12    3 x f32     wrist position, m, tracker frame
  112     16    4 x f32     wrist orientation, unit quaternion (w, x, y, z), tracker frame
  128     4     u32         CRC-32 (zlib) of bytes 0..127

``parse_packet`` is strict: wrong size, magic, version, side, reserved flags or CRC, any NaN/inf,
any angle outside ``ANGLE_LIMITS``, a wrist position beyond ``MAX_WRIST_POS_M`` or a quaternion whose
norm is not within ``QUAT_NORM_TOLERANCE`` of 1 raises ``PacketError`` with a reason code.
``GloveStream`` counts every drop by reason, and also drops stale (repeated / older) sequence numbers.
"""
from __future__ import annotations

import math
import struct
import zlib
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from .retarget import HUMAN_JOINTS, N_HUMAN

MAGIC = b"TCGL"
VERSION = 1
_BODY = struct.Struct("<4sBBHIdf" + "f" * (N_HUMAN - 1) + "3f4f")  # 20 floats of angles, then 3 + 4
_CRC = struct.Struct("<I")
BODY_SIZE = _BODY.size            # 128
PACKET_SIZE = BODY_SIZE + _CRC.size  # 132
FLAG_WRIST = 0x0001
KNOWN_FLAGS = FLAG_WRIST
MAX_WRIST_POS_M = 3.0
QUAT_NORM_TOLERANCE = 0.05
MAX_TIMESTAMP_S = 1e10


def _angle_limits() -> np.ndarray:
    """(20, 2) accepted range of each angle (rad): wide physiological limits, glove over-read included."""
    lim = np.empty((N_HUMAN, 2))
    for i, name in enumerate(HUMAN_JOINTS):
        if name == "thumb_cmc_spread":
            lim[i] = (-0.8, 1.8)
        elif name.endswith("spread"):
            lim[i] = (-0.8, 0.8)
        else:
            lim[i] = (-0.8, 2.4)
    return lim


ANGLE_LIMITS = _angle_limits()

REASONS = ("size", "magic", "version", "side", "flags", "crc", "non_finite", "timestamp", "angle_range",
           "wrist_range", "quaternion", "stale")


class PacketError(ValueError):
    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


@dataclass(frozen=True)
class GloveFrame:
    seq: int
    timestamp: float
    angles: np.ndarray               # (20,) rad
    wrist_pos: np.ndarray            # (3,) m
    wrist_quat: np.ndarray           # (4,) unit (w, x, y, z)
    side: int = 0
    has_wrist: bool = True


def encode_frame(frame: GloveFrame) -> bytes:
    """The datagram for one frame (does not validate: a sender may use it to make bad packets too)."""
    flags = FLAG_WRIST if frame.has_wrist else 0
    body = _BODY.pack(MAGIC, VERSION, frame.side, flags, frame.seq & 0xFFFFFFFF, float(frame.timestamp),
                      *np.asarray(frame.angles, dtype=np.float64).tolist(),
                      *np.asarray(frame.wrist_pos, dtype=np.float64).tolist(),
                      *np.asarray(frame.wrist_quat, dtype=np.float64).tolist())
    return body + _CRC.pack(zlib.crc32(body) & 0xFFFFFFFF)


def parse_packet(data: bytes) -> GloveFrame:
    """Validate one datagram and return its frame, or raise ``PacketError`` (reason in ``REASONS``)."""
    if len(data) != PACKET_SIZE:
        raise PacketError("size", f"{len(data)} bytes, expected {PACKET_SIZE}")
    if data[:4] != MAGIC:
        raise PacketError("magic")
    if data[4] != VERSION:
        raise PacketError("version", f"version {data[4]}, this parser reads {VERSION}")
    body = data[:BODY_SIZE]
    (crc,) = _CRC.unpack_from(data, BODY_SIZE)
    if zlib.crc32(body) & 0xFFFFFFFF != crc:
        raise PacketError("crc")
    fields_ = _BODY.unpack(body)
    _, _, side, flags, seq, stamp = fields_[:6]
    if side not in (0, 1):
        raise PacketError("side", str(side))
    if flags & ~KNOWN_FLAGS:
        raise PacketError("flags", hex(flags))
    values = np.array(fields_[6:], dtype=np.float64)
    if not (math.isfinite(stamp) and np.isfinite(values).all()):
        raise PacketError("non_finite")
    if not 0.0 <= stamp < MAX_TIMESTAMP_S:
        raise PacketError("timestamp", str(stamp))
    angles, pos, quat = values[:N_HUMAN], values[N_HUMAN:N_HUMAN + 3], values[N_HUMAN + 3:]
    bad = (angles < ANGLE_LIMITS[:, 0]) | (angles > ANGLE_LIMITS[:, 1])
    if bad.any():
        raise PacketError("angle_range", ", ".join(HUMAN_JOINTS[i] for i in np.flatnonzero(bad)))
    has_wrist = bool(flags & FLAG_WRIST)
    if has_wrist:
        if np.abs(pos).max() > MAX_WRIST_POS_M:
            raise PacketError("wrist_range", str(pos.tolist()))
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
            raise PacketError("quaternion", f"norm {norm:.4f}")
        quat = quat / norm
    else:
        pos, quat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    return GloveFrame(seq=int(seq), timestamp=float(stamp), angles=angles, wrist_pos=pos, wrist_quat=quat,
                      side=int(side), has_wrist=has_wrist)


def seq_newer(seq: int, last: int) -> bool:
    """True when ``seq`` comes after ``last`` modulo 2^32 (serial-number arithmetic, RFC 1982)."""
    diff = (seq - last) & 0xFFFFFFFF
    return 0 < diff < 0x80000000


@dataclass
class GloveStream:
    """Stateful filter: parse, drop and count bad or stale packets, keep the newest good frame."""

    accepted: int = 0
    dropped: Counter = field(default_factory=Counter)
    last: GloveFrame | None = None

    @property
    def n_dropped(self) -> int:
        return sum(self.dropped.values())

    def feed(self, data: bytes) -> GloveFrame | None:
        try:
            frame = parse_packet(data)
        except PacketError as err:
            self.dropped[err.reason] += 1
            return None
        if self.last is not None and not seq_newer(frame.seq, self.last.seq):
            self.dropped["stale"] += 1
            return None
        self.accepted += 1
        self.last = frame
        return frame

    def reset_sequence(self) -> None:
        """Forget the last sequence number (a glove that restarted counts from 0 again)."""
        self.last = None

    def stats(self) -> dict:
        return {"accepted": self.accepted, "dropped": self.n_dropped, "dropped_by_reason": dict(self.dropped)}
