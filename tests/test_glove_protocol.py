"""Glove protocol v1: round trip, strict rejection, and a >= 10,000-packet fuzz over a real UDP socket."""
import math
import struct
import time
import zlib

import numpy as np
import pytest

from lerobot_telecatch.daim.glove_protocol import (ANGLE_LIMITS, BODY_SIZE, PACKET_SIZE, GloveFrame, GloveStream,
                                                   PacketError, encode_frame, parse_packet, seq_newer)
from lerobot_telecatch.daim.glove_udp import GloveUDPReceiver, GloveUDPSender
from lerobot_telecatch.daim.replay import GloveRecorder, GloveReplay, read_records


def _frame(seq=1, t=10.0, rng=None):
    rng = rng or np.random.default_rng(seq)
    lo, hi = ANGLE_LIMITS[:, 0], ANGLE_LIMITS[:, 1]
    angles = (lo + (hi - lo) * rng.uniform(0.1, 0.9, size=20)).astype(np.float32).astype(np.float64)
    q = rng.normal(size=4)
    return GloveFrame(seq=seq, timestamp=t, angles=angles, wrist_pos=rng.uniform(-0.5, 0.5, 3),
                      wrist_quat=q / np.linalg.norm(q))


def _recrc(body: bytes) -> bytes:
    return body[:BODY_SIZE] + struct.pack("<I", zlib.crc32(body[:BODY_SIZE]) & 0xFFFFFFFF)


def test_round_trip_and_size():
    f = _frame()
    data = encode_frame(f)
    assert len(data) == PACKET_SIZE == 132
    g = parse_packet(data)
    assert g.seq == f.seq and g.timestamp == f.timestamp
    assert np.allclose(g.angles, f.angles, atol=1e-6) and np.allclose(g.wrist_quat, f.wrist_quat, atol=1e-6)


@pytest.mark.parametrize("mutate,reason", [
    (lambda d: d + b"\0", "size"), (lambda d: d[:-1], "size"), (lambda d: b"", "size"),
    (lambda d: b"XXXX" + d[4:], "magic"), (lambda d: _recrc(d[:4] + b"\x02" + d[5:]), "version"),
    (lambda d: _recrc(d[:5] + b"\x07" + d[6:]), "side"), (lambda d: _recrc(d[:6] + b"\x02\x00" + d[8:]), "flags"),
    (lambda d: d[:50] + bytes([d[50] ^ 1]) + d[51:], "crc"),
    (lambda d: _recrc(d[:20] + struct.pack("<f", math.nan) + d[24:]), "non_finite"),
    (lambda d: _recrc(d[:20] + struct.pack("<f", math.inf) + d[24:]), "non_finite"),
    (lambda d: _recrc(d[:12] + struct.pack("<d", math.inf) + d[20:]), "non_finite"),
    (lambda d: _recrc(d[:12] + struct.pack("<d", -1.0) + d[20:]), "timestamp"),
    (lambda d: _recrc(d[:24] + struct.pack("<f", 3.0) + d[28:]), "angle_range"),
    (lambda d: _recrc(d[:100] + struct.pack("<f", 9.0) + d[104:]), "wrist_range"),
    (lambda d: _recrc(d[:112] + struct.pack("<4f", 2, 0, 0, 0) + d[128:]), "quaternion"),
])
def test_strict_rejections(mutate, reason):
    with pytest.raises(PacketError) as err:
        parse_packet(mutate(encode_frame(_frame())))
    assert err.value.reason == reason


def test_stale_sequence_dropped_and_wraparound():
    s = GloveStream()
    assert s.feed(encode_frame(_frame(seq=5))) is not None
    assert s.feed(encode_frame(_frame(seq=5))) is None and s.feed(encode_frame(_frame(seq=3))) is None
    assert s.dropped["stale"] == 2
    assert seq_newer(0, 0xFFFFFFFF) and not seq_newer(0xFFFFFFFF, 0)


def _bad_packets(rng, n):
    """n malformed datagrams of every kind (each is invalid by construction)."""
    good = encode_frame(_frame(seq=1, rng=rng))
    kinds = []
    for i in range(n):
        k = i % 8
        d = bytearray(good)
        if k == 0:    # random garbage of random size (oversized included)
            d = bytearray(rng.bytes(int(rng.integers(0, 3000))))
            if len(d) == PACKET_SIZE:
                d = d + b"!"
        elif k == 1:  # oversized: a valid packet with a tail
            d = d + rng.bytes(int(rng.integers(1, 2000)))
        elif k == 2:  # truncated
            d = d[:int(rng.integers(0, PACKET_SIZE))]
        elif k == 3:  # random bit flip (CRC catches it)
            j = int(rng.integers(0, PACKET_SIZE))
            d[j] ^= 1 << int(rng.integers(0, 8))
        elif k in (4, 5):  # NaN / inf in a float field, CRC recomputed
            off = 20 + 4 * int(rng.integers(0, 27))
            d[off:off + 4] = struct.pack("<f", [math.nan, math.inf, -math.inf][int(rng.integers(0, 3))])
            d = bytearray(_recrc(bytes(d)))
        elif k == 6:  # out-of-range angle, CRC recomputed
            off = 20 + 4 * int(rng.integers(0, 20))
            d[off:off + 4] = struct.pack("<f", float(rng.choice([-1, 1]) * rng.uniform(2.5, 1e6)))
            d = bytearray(_recrc(bytes(d)))
        else:  # wrist out of range or a non-unit quaternion, CRC recomputed
            if rng.random() < 0.5:
                d[100:104] = struct.pack("<f", float(rng.uniform(3.5, 1e5)))
            else:
                d[112:128] = struct.pack("<4f", *(rng.normal(size=4) * 5 + 3))
            d = bytearray(_recrc(bytes(d)))
        kinds.append(bytes(d))
    return kinds


def test_fuzz_ten_thousand_packets_in_process():
    rng = np.random.default_rng(0)
    stream = GloveStream()
    bad = _bad_packets(rng, 10_000)
    for data in bad:
        assert stream.feed(data) is None
    assert stream.n_dropped == 10_000 and stream.accepted == 0
    assert set(stream.dropped) >= {"size", "crc", "non_finite", "angle_range"}


def test_fuzz_over_real_udp_socket_nothing_invalid_comes_out():
    rng = np.random.default_rng(1)
    bad = _bad_packets(rng, 10_000)
    with GloveUDPReceiver(port=0, timeout_s=5.0) as rx, GloveUDPSender(port=rx.port) as tx:
        seq, good_sent, out = 0, 0, []
        for i, data in enumerate(bad):
            tx.send_raw(data)
            if i % 100 == 0:  # interleave valid frames
                seq += 1
                tx.send_frame(_frame(seq=seq, t=float(seq), rng=rng))
                good_sent += 1
            if i % 50 == 0:
                f = rx.poll()
                if f is not None:
                    out.append(f)
        deadline = time.monotonic() + 5
        while rx.stream.accepted + rx.stream.n_dropped < len(bad) + good_sent and time.monotonic() < deadline:
            f = rx.poll()
            if f is not None:
                out.append(f)
            time.sleep(0.001)
        total = rx.stream.accepted + rx.stream.n_dropped
        assert total == len(bad) + good_sent, "datagrams lost on loopback"
        assert rx.stream.n_dropped == len(bad) and rx.stream.accepted == good_sent
        for f in out:
            assert np.isfinite(f.angles).all() and np.isfinite(f.wrist_pos).all()
            assert ((f.angles >= ANGLE_LIMITS[:, 0]) & (f.angles <= ANGLE_LIMITS[:, 1])).all()
            assert abs(np.linalg.norm(f.wrist_quat) - 1) < 1e-6


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_silent_glove_falls_back_within_one_tick_and_recovers(caplog):
    clock = FakeClock()
    tick = 1 / 60
    with GloveUDPReceiver(port=0, timeout_s=0.1, clock=clock) as rx, GloveUDPSender(port=rx.port) as tx:
        seq = 0
        for _ in range(10):  # a live glove at 60 Hz
            seq += 1
            tx.send_frame(_frame(seq=seq))
            time.sleep(0.002)
            assert rx.poll() is not None
            clock.t += tick
        last_rx = rx.last_rx
        ticks = 0
        with caplog.at_level("WARNING"):
            while rx.poll() is not None:  # silence: the first tick past the timeout reports it
                clock.t += tick
                ticks += 1
        assert clock.t - last_rx > 0.1 and clock.t - last_rx <= 0.1 + tick + 1e-9
        assert rx.n_silences == 1 and "silent" in caplog.text
        tx.send_frame(_frame(seq=1))  # reconnect: the glove restarted its sequence numbers
        time.sleep(0.005)
        assert rx.poll() is not None and rx.n_recoveries == 1 and rx.alive


def test_record_and_replay(tmp_path):
    path = tmp_path / "stream.tcglove"
    frames = [_frame(seq=i + 1, t=i / 60) for i in range(30)]
    with GloveRecorder(path) as rec:
        for i, f in enumerate(frames):
            rec.write(f, t=i / 60)
        rec.write_raw(b"garbage", t=0.6)
    assert len(read_records(path)) == 31
    rp = GloveReplay(path)
    assert len(rp) == 30 and rp.stream.dropped["size"] == 1
    assert rp.frame_at(-0.1) is None
    assert rp.frame_at(10 / 60 + 1e-4).seq == 11
    assert rp.frame_at(5.0).seq == 30
    with GloveUDPReceiver(port=0) as rx, GloveUDPSender(port=rx.port) as tx:
        assert rp.send_realtime(tx, speed=50.0) == 30
        time.sleep(0.01)
        assert rx.poll().seq == 30 and rx.stream.accepted == 30
