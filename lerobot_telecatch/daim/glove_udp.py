"""UDP glove receiver (and a small sender for bridges and tests).

``GloveUDPReceiver.poll()`` is non-blocking: it drains every datagram waiting on the socket through the
strict parser (``glove_protocol.GloveStream``) and returns the newest valid frame if one arrived within
``timeout_s``, else None. Call it once per control tick: a glove that goes silent is reported (one
warning) at the first tick past the timeout, so the caller falls back to the policy alone within one
tick; the first valid packet after that restores it (one info line), including a glove that restarted
its sequence numbers.
"""
from __future__ import annotations

import logging
import socket
import time

from .glove_protocol import PACKET_SIZE, GloveFrame, GloveStream, encode_frame

_log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 47810
RECV_BUFFER = 4096  # larger than a packet, so an oversized datagram arrives whole and is rejected by size
MAX_DRAIN = 1024    # datagrams read per poll at most (bounded work per tick)


class GloveUDPReceiver:
    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, timeout_s: float = 0.1,
                 clock=time.monotonic):
        self.host, self.timeout_s, self.clock = host, timeout_s, clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]  # port=0 picks a free one
        self.stream = GloveStream()
        self.last_frame: GloveFrame | None = None
        self.last_rx: float | None = None   # receiver clock at the newest valid frame
        self.alive = False
        self.n_silences = 0
        self.n_recoveries = 0

    def poll(self) -> GloveFrame | None:
        """Drain the socket; the newest fresh frame, or None when the glove is silent."""
        now = self.clock()
        for _ in range(MAX_DRAIN):
            try:
                data = self.sock.recv(RECV_BUFFER)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as err:  # e.g. ICMP errors surfaced on some platforms: count and go on
                self.stream.dropped["socket_error"] += 1
                _log.debug("glove socket error: %s", err)
                break
            frame = self.stream.feed(data)
            if frame is not None:
                self.last_frame, self.last_rx = frame, now
        fresh = self.last_rx is not None and now - self.last_rx <= self.timeout_s
        if fresh and not self.alive:
            if self.n_silences:
                self.n_recoveries += 1
                _log.info("glove on udp://%s:%d is back: teleoperation resumes", self.host, self.port)
            self.alive = True
        elif not fresh and self.alive:
            self.alive = False
            self.n_silences += 1
            self.stream.reset_sequence()  # a restarted glove may count from 0 again
            _log.warning("glove on udp://%s:%d silent for more than %.0f ms: falling back to the policy alone",
                         self.host, self.port, 1000 * self.timeout_s)
        return self.last_frame if fresh else None

    def stats(self) -> dict:
        return {**self.stream.stats(), "silences": self.n_silences, "recoveries": self.n_recoveries,
                "alive": self.alive}

    def close(self) -> None:
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class GloveUDPSender:
    """Sends frames (or raw bytes) to a receiver; what a glove bridge runs."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT):
        self.addr = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.seq = 0

    def send_frame(self, frame: GloveFrame) -> None:
        self.sock.sendto(encode_frame(frame), self.addr)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def close(self) -> None:
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


__all__ = ["GloveUDPReceiver", "GloveUDPSender", "DEFAULT_HOST", "DEFAULT_PORT", "PACKET_SIZE"]
