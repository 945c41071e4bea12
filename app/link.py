"""One MAVLink 2 link over UDP: addresses, per-datagram parsing, signing, drop counters, `.tlog`.

Both endpoints (the vehicle and the companion) talk through `Link`. Each UDP datagram is parsed
by a fresh pymavlink parser, so a truncated or random datagram can never hold bytes that swallow
the message in the next one. With a signing key, only messages signed with that key and with a
timestamp newer than the stream's last are accepted; the rest are dropped and counted. The
signature is checked here rather than by pymavlink's parser because pymavlink advances a stream's
replay window before it verifies the hash, so one forged packet could lock a real sender out.
"""

from __future__ import annotations

import errno
import hashlib
import socket
import struct
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from pymavlink.dialects.v20 import common as mavlink

# MAVLink signing timestamps count 10 µs units since 2015-01-01 00:00:00 UTC
_SIGNING_EPOCH = 1420070400
_REPLAY_WINDOW = 6_000_000  # a new stream may start at most one minute behind our clock


@dataclass(frozen=True)
class Address:
    """`udpin:HOST:PORT` (listen, answer the last sender) or `udpout:HOST:PORT` (send there)."""

    mode: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.mode}:{self.host}:{self.port}"


def parse_address(text: str) -> Address:
    """Parse a link URL; `udp:` is `udpin:` as in MAVProxy and mavutil."""
    parts = text.split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udpout", "udp"):
        raise ValueError(f"link URL {text!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
    mode, host, port_text = parts
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"link URL {text!r}: port {port_text!r} is not a number") from None
    if not 0 <= port < 65536 or (mode == "udpout" and port == 0):
        raise ValueError(f"link URL {text!r}: port {port} out of range")
    return Address("udpin" if mode == "udp" else mode, host or "127.0.0.1", port)


def read_key(path: Path) -> bytes:
    """A signing key file: 32 raw bytes, or a passphrase whose SHA-256 is the key (as MAVProxy's
    `signing setup` derives it); surrounding whitespace is ignored."""
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise ValueError(f"signing key {path}: {err.strerror}") from None
    if len(raw) == 32:
        return raw
    text = raw.strip()
    if not text:
        raise ValueError(f"signing key {path}: the file is empty")
    return hashlib.sha256(text).digest()


def signing_now() -> int:
    return int((time.time() - _SIGNING_EPOCH) * 100_000)


class Tlog:
    """A telemetry log: per message an 8-byte big-endian µs timestamp, then the message's bytes."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.file: BinaryIO = path.open("wb")

    def write(self, buf: bytes) -> None:
        self.file.write(struct.pack(">Q", int(time.time() * 1e6)) + bytes(buf))
        self.file.flush()  # a killed process keeps everything up to its last message

    def close(self) -> None:
        self.file.close()


class Link:
    """A UDP MAVLink 2 endpoint that sends as (system, component) and drops what it must not accept."""

    def __init__(
        self,
        address: Address,
        system: int,
        component: int,
        key: bytes | None = None,
        tlog: Tlog | None = None,
        link_id: int = 0,
    ) -> None:
        self.address, self.key, self.tlog = address, key, tlog
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if address.mode == "udpin":
            self.sock.bind((address.host, address.port))
            self.peer: tuple[str, int] | None = None
        else:
            self.sock.bind(("127.0.0.1" if address.host in ("127.0.0.1", "localhost") else "", 0))
            self.peer = (address.host, address.port)
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(self, system, component)  # encodes; `write` below sends
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = signing_now()
        self.streams: dict[tuple[int, int, int], int] = {}
        self.dropped: Counter[str] = Counter()
        self.received = 0

    @property
    def bound(self) -> Address:
        """The address actually bound (an `udpin` on port 0 learns its port here)."""
        host, port = self.sock.getsockname()
        return Address(self.address.mode, host, port)

    def fileno(self) -> int:
        return self.sock.fileno()

    def write(self, buf: bytes) -> None:
        """Called by pymavlink's `*_send`; also forwards raw messages of another link."""
        if self.peer is None:
            return  # an udpin link answers only once somebody has spoken
        if self.tlog is not None:
            self.tlog.write(buf)
        try:
            self.sock.sendto(bytes(buf), self.peer)
        except OSError as err:  # nobody listening yet, or a full buffer: telemetry is best effort
            if err.errno not in (errno.ECONNREFUSED, errno.EAGAIN, errno.ENOBUFS):
                raise

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.mav.send(msg)

    def receive(self) -> list[mavlink.MAVLink_message]:
        """Every acceptable message of the datagrams waiting on the socket (non-blocking)."""
        out: list[mavlink.MAVLink_message] = []
        while True:
            try:
                data, sender = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:
                continue  # an ICMP error for an earlier send
            if self.address.mode == "udpin":
                self.peer = sender
            out.extend(self._parse(data))

    def _parse(self, data: bytes) -> list[mavlink.MAVLink_message]:
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises more than MAVError on some byte patterns
            self.dropped["malformed"] += 1
            return []
        if parser.buf_len() > 0:
            self.dropped["truncated"] += 1
        accepted = []
        for msg in msgs:
            if isinstance(msg, mavlink.MAVLink_bad_data | mavlink.MAVLink_unknown):
                self.dropped["malformed"] += 1
                continue
            reason = self._signature_problem(msg)
            if reason:
                self.dropped[reason] += 1
                continue
            self.received += 1
            if self.tlog is not None:
                self.tlog.write(msg.get_msgbuf())
            accepted.append(msg)
        return accepted

    def _signature_problem(self, msg: mavlink.MAVLink_message) -> str | None:
        """Why a message must be dropped under signing ('unsigned', 'bad_signature', 'replayed')."""
        if self.key is None:
            return None
        buf = bytes(msg.get_msgbuf())
        if buf[0] != mavlink.PROTOCOL_MARKER_V2 or not buf[2] & mavlink.MAVLINK_IFLAG_SIGNED:
            return "unsigned"
        if hashlib.sha256(self.key + buf[:-6]).digest()[:6] != buf[-6:]:
            return "bad_signature"
        link_id = buf[-13]
        stamp = int.from_bytes(buf[-12:-6], "little")
        stream = (link_id, msg.get_srcSystem(), msg.get_srcComponent())
        last = self.streams.get(stream)
        if (last is not None and stamp <= last) or (last is None and stamp + _REPLAY_WINDOW < signing_now()):
            return "replayed"
        self.streams[stream] = stamp
        return None

    def close(self) -> None:
        self.sock.close()
