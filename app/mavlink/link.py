"""One MAVLink 2 link over UDP: addresses, per-datagram parsing, signing, drop counters, `.tlog`.

Both endpoints (the vehicle and the companion) talk through `Link`. Each UDP datagram is parsed
by a fresh pymavlink parser, so a truncated or random datagram can never hold bytes that swallow
the message in the next one. With a signing key, only messages signed with that key and with a
timestamp newer than the stream's last are accepted; the rest are dropped and counted. The
signature is checked here rather than by pymavlink's parser because pymavlink advances a stream's
replay window before it verifies the hash, so one forged packet could lock a real sender out.
"""

from __future__ import annotations

import hashlib
import json
import socket
import struct
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Protocol, TextIO

from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.domain import limits

# MAVLink signing timestamps count 10 µs units since 2015-01-01 00:00:00 UTC
_SIGNING_EPOCH = 1420070400
_REPLAY_WINDOW = 6_000_000  # a new stream may start at most one minute behind our clock
REJECT_LOG_BYTES = 50_000_000
PEER_SILENCE_S = 5.0
LOOPBACK = ("127.0.0.1", "localhost")
# (system, component) of the two endpoints, as PX4 numbers an autopilot and its onboard computer
VEHICLE_ID = (1, mavlink.MAV_COMP_ID_AUTOPILOT1)
COMPANION_ID = (1, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)


@dataclass(frozen=True)
class Address:
    """`udpin:HOST:PORT` (listen, answer the last sender) or `udpout:HOST:PORT` (send there);
    `option` is the command-line option it came from, for errors that name it."""

    mode: str
    host: str
    port: int
    option: str = field(default="", compare=False)

    def __str__(self) -> str:
        return f"{self.mode}:{self.host}:{self.port}"

    @property
    def where(self) -> str:
        return f"{self.option} {self}" if self.option else str(self)


def parse_address(text: str, option: str = "") -> Address:
    """Parse a link URL; `udp:` is `udpin:` as in MAVProxy and mavutil."""
    where = f"{option} {text}" if option else f"link URL {text!r}"
    parts = text.split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udpout", "udp"):
        raise ValueError(f"{where}: expected udpin:HOST:PORT or udpout:HOST:PORT")
    mode, host, port_text = parts
    mode = "udpin" if mode == "udp" else mode
    port = limits.port(port_text, where, listening=mode == "udpin")
    return Address(mode, host or "127.0.0.1", port, option)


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
    """A telemetry log: per message an 8-byte big-endian µs timestamp, then the message's bytes.

    It holds every message received and every message sent to a peer heard in the last
    PEER_SILENCE_S, except what the sender marks as not worth keeping (the vehicle's telemetry
    streams while it is disarmed); what goes to nobody (a ground-station port nobody listens on)
    is not kept either. With `everything` set it holds all. It opens for appending, never truncating.

    pymavlink's log reader loses its place on bytes that are not a message, so the datagrams a
    link drops go beside it, to `NAME.rejected.jsonl` (time, sender, reasons, hex bytes; at most
    REJECT_LOG_BYTES, then only counted): together the two hold every byte received."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.file: BinaryIO = path.open("ab")  # never truncates: an earlier session's log stays
        self.rejected_path = path.with_suffix(".rejected.jsonl")
        self.everything = False  # also what goes to nobody, and idle telemetry
        self.rejected: TextIO | None = None
        self.rejected_bytes = 0

    def write(self, buf: bytes) -> None:
        self.file.write(struct.pack(">Q", int(time.time() * 1e6)) + bytes(buf))
        self.file.flush()  # a killed process keeps everything up to its last message

    def reject(self, sender: tuple[str, int], reasons: list[str], data: bytes) -> None:
        if self.rejected_bytes > REJECT_LOG_BYTES:
            return
        if self.rejected is None:
            self.rejected = self.rejected_path.open("a")
        line = json.dumps({"t": time.time(), "from": f"{sender[0]}:{sender[1]}", "reasons": reasons,
                           "hex": data.hex()})  # fmt: skip
        self.rejected.write(line + "\n")
        self.rejected.flush()
        self.rejected_bytes += len(line) + 1

    def close(self) -> None:
        self.file.close()
        if self.rejected is not None:
            self.rejected.close()


class _Mavlink(mavlink.MAVLink):
    """pymavlink's encoder, with the signing clock kept on the wall clock: pymavlink only adds 1
    (10 µs) per packet, so a long-running sender would fall behind real time and a peer that
    joins a minute later would take its stream for a replay."""

    def send(self, mavmsg: mavlink.MAVLink_message, force_mavlink1: bool = False) -> None:
        if self.signing.sign_outgoing:
            self.signing.timestamp = max(self.signing.timestamp, signing_now())
        super().send(mavmsg, force_mavlink1=force_mavlink1)


def statustexts(text: str, severity: int, chunk_id: int) -> list[mavlink.MAVLink_message]:
    """STATUSTEXT for any length: one message, or MAVLink 2 chunks of 50 characters sharing an id."""
    raw = text.encode()
    if len(raw) <= 50:
        return [mavlink.MAVLink_statustext_message(severity, raw, 0, 0)]
    chunks, current = [], b""
    for ch in text:  # split between characters, never inside one's UTF-8 bytes
        b = ch.encode()
        if len(current) + len(b) > 50:
            chunks.append(current)
            current = b""
        current += b
    chunks.append(current)
    if len(chunks[-1]) == 50:
        chunks.append(b"")  # a full last chunk needs an empty one after it to end the text
    return [mavlink.MAVLink_statustext_message(severity, c, chunk_id, i) for i, c in enumerate(chunks)]


class Announcer:
    """Events and refusals as STATUSTEXT through `send` (in MAVLink 2 chunks if long) and as a
    `WHO: text` line on stderr, which `tpfc run` echoes live."""

    def __init__(
        self, send: Callable[[mavlink.MAVLink_message], None], who: str, quiet: bool = False
    ) -> None:
        self.send, self.who, self.quiet = send, who, quiet
        self.text_id = 0

    def __call__(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.text_id = self.text_id % 0xFFFF + 1
        for msg in statustexts(text, severity, self.text_id):
            self.send(msg)
        if not self.quiet:
            self.log(text)

    def log(self, text: str) -> None:
        """A line on stderr only (what the links need not hear)."""
        print(f"{self.who}: {text}", file=sys.stderr, flush=True)


class Endpoint(Protocol):
    """What the vehicle's services need of a link (a `Link`, or a recording fake in unit tests):
    sending a message, forwarding another link's raw bytes, and its counters."""

    dropped: Counter[str]
    received: int

    def send(self, msg: mavlink.MAVLink_message, keep: bool = True) -> None: ...

    def write(self, buf: bytes) -> None: ...


# what a service does with one message addressed to it, from the link it came on
Handler = Callable[[Endpoint, mavlink.MAVLink_message], None]


class Announce(Protocol):
    """Tell both links (STATUSTEXT) and the log: how services report events and refusals."""

    def __call__(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None: ...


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
        self.peer: tuple[str, int] | None = None
        if address.mode == "udpout":
            self.peer = (limits.host(address.host, address.where), address.port)
        host = address.host if address.mode == "udpin" else "127.0.0.1" if address.host in LOOPBACK else ""
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, address.port if address.mode == "udpin" else 0))
        except OSError as err:
            self.sock.close()
            what = f"port {address.port} on {address.host}" if address.mode == "udpin" else "a local port"
            raise OSError(f"{address.where}: cannot bind {what}: {err.strerror}") from None
        self.peer_heard = -float("inf")
        self.keeping = True  # the message being sent goes to the tlog (see `send`)
        self.sock.setblocking(False)
        self.mav = _Mavlink(self, system, component)  # encodes; `write` below sends
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = signing_now()
        self.streams: dict[tuple[int, int, int], int] = {}
        self.dropped: Counter[str] = Counter()
        self.received = self.send_errors = 0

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
        if self.tlog is not None and (self.tlog.everything or (self.keeping and self.heard())):
            self.tlog.write(buf)
        try:
            self.sock.sendto(bytes(buf), self.peer)
        except OSError:  # nobody listening, a full buffer, no route: UDP is best effort
            self.send_errors += 1

    def send(self, msg: mavlink.MAVLink_message, keep: bool = True) -> None:
        """Encode and send `msg`; `keep` False: not worth a place in the tlog (idle telemetry)."""
        self.keeping = keep
        try:
            self.mav.send(msg)
        finally:
            self.keeping = True

    def receive(self, max_datagrams: int = 256) -> list[mavlink.MAVLink_message]:
        """The acceptable messages of up to `max_datagrams` waiting datagrams (non-blocking; the
        cap keeps a flood from starving the caller's loop)."""
        out: list[mavlink.MAVLink_message] = []
        for _ in range(max_datagrams):
            try:
                data, sender = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue  # an ICMP error for an earlier send
            if not self._from_peer(sender):
                self._drop("foreign_sender", sender, data)
                continue
            before = self.dropped.copy()
            accepted = self._parse(data)
            reasons = sorted(k for k, n in self.dropped.items() if n > before[k])
            if reasons and self.tlog is not None:
                self.tlog.reject(sender, reasons, data)
            if accepted:
                self.peer, self.peer_heard = sender, time.monotonic()
            out.extend(accepted)
        return out

    def _drop(self, reason: str, sender: tuple[str, int], data: bytes) -> None:
        self.dropped[reason] += 1
        if self.tlog is not None:
            self.tlog.reject(sender, [reason], data)

    def heard(self) -> bool:
        """The peer has spoken in the last PEER_SILENCE_S (somebody listens)."""
        return time.monotonic() - self.peer_heard < PEER_SILENCE_S

    def _from_peer(self, sender: tuple[str, int]) -> bool:
        """An `udpout` link hears only the address it sends to; an `udpin` link, once a sender of
        acceptable messages has become its peer, only that peer until it has been silent for
        PEER_SILENCE_S (so a restarted peer can take its place)."""
        if self.address.mode == "udpout" or self.heard():
            return sender == self.peer
        return True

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
            if isinstance(msg, mavlink.MAVLink_bad_data):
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
        stream = (link_id, buf[5], buf[6])  # system and component, from the header bytes
        last = self.streams.get(stream)
        if (last is not None and stamp <= last) or (last is None and stamp + _REPLAY_WINDOW < signing_now()):
            return "replayed"
        self.streams[stream] = stamp
        return None

    def close(self) -> None:
        self.sock.close()
