"""A UDP relay that loses, duplicates, delays and reorders datagrams: the link's faults, on demand.

It sits between a MAVLink `udpout` end (the vehicle's `--companion` or `--gcs`, sent to
`relay.port`) and a `udpin` end on `target_port` (the companion, a ground station), on loopback
only, and forwards each datagram one way or the other after drawing its fate from that
direction's own seeded random stream: dropped with probability `loss`, sent twice with
probability `duplicate`, held `delay_s`, and with probability `reorder` held `hold_s` more, so
the datagrams after it overtake it. Three numbers are drawn per datagram whatever the faults, so
a stream's draws do not depend on which faults are on. A blackout drops everything, both ways,
for a while. `watch(direction, datagram)`, if given, sees every datagram before its fate is
drawn (in the relay's thread), so a test can change the faults at a moment the traffic marks.

Bounded: at most MAX_HELD datagrams wait at a time (more are dropped and counted), and the thread
stops by itself after `lifetime_s`.

By hand, between a vehicle and a companion listening on 14540 (the counts are printed at the end):

    python tests/relay.py 14540 --port 14541 --loss 0.05 --seconds 600
    tpfc sim car --lockstep --companion udpout:127.0.0.1:14541
"""

from __future__ import annotations

import argparse
import contextlib
import heapq
import random
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

LOOPBACK = "127.0.0.1"
OUT, BACK = "out", "back"  # from the udpout end to the target, and the target's answers
MAX_HELD = 10_000


@dataclass(frozen=True)
class Faults:
    """What happens to the datagrams of one direction."""

    loss: float = 0.0  # probability a datagram is dropped
    duplicate: float = 0.0  # probability it is sent twice
    delay_s: float = 0.0  # every datagram held this long
    reorder: float = 0.0  # probability it is held `hold_s` longer, so later ones overtake it
    hold_s: float = 0.0


CLEAN = Faults()


@dataclass
class Counts:
    """What became of one direction's datagrams."""

    received: int = 0
    sent: int = 0
    lost: int = 0  # by `loss`
    duplicated: int = 0
    held: int = 0  # held back by `reorder`
    blacked_out: int = 0
    overflow: int = 0  # dropped because MAX_HELD were waiting


@dataclass(order=True)
class _Held:
    due: float
    order: int
    direction: str = field(compare=False)
    data: bytes = field(compare=False)


class Relay:
    """A running relay towards `127.0.0.1:target_port`; `port` is where the udpout end sends."""

    def __init__(
        self,
        target_port: int,
        faults: Faults = CLEAN,
        *,
        back: Faults | None = None,
        seed: int = 0,
        watch: Callable[[str, bytes], None] | None = None,
        lifetime_s: float = 300.0,
        port: int = 0,
    ) -> None:
        """`faults` for both directions, or for OUT alone when `back` is given; `port` 0: any free one."""
        self.target = (LOOPBACK, target_port)
        self.front = self._socket(port)  # the udpout end sends here and gets the answers from here
        self.rear = self._socket(0)  # to and from the target
        self.port = self.front.getsockname()[1]
        self.sender: tuple[str, int] | None = None  # the udpout end, once it has sent
        self.lock = threading.Lock()
        self.faults = {OUT: faults, BACK: faults if back is None else back}
        self.random = {OUT: random.Random(2 * seed), BACK: random.Random(2 * seed + 1)}
        self.counts = {OUT: Counts(), BACK: Counts()}
        self.watch, self.dark_until, self.order = watch, 0.0, 0
        self.waiting: list[_Held] = []
        self.stopping = threading.Event()
        self.ends = time.monotonic() + lifetime_s
        self.thread = threading.Thread(target=self._run, name=f"relay:{self.port}", daemon=True)
        self.thread.start()

    @staticmethod
    def _socket(port: int) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((LOOPBACK, port))
        sock.setblocking(False)
        return sock

    def __enter__(self) -> Relay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def set_faults(self, faults: Faults, back: Faults | None = None) -> None:
        """From the next datagram on: `faults` both ways, or OUT's when `back` is given."""
        with self.lock:
            self.faults = {OUT: faults, BACK: faults if back is None else back}

    def blackout(self, seconds: float) -> None:
        """Drop every datagram, both ways, for `seconds` from now."""
        with self.lock:
            self.dark_until = time.monotonic() + seconds

    def close(self) -> None:
        self.stopping.set()
        self.thread.join(timeout=5)
        self.front.close()
        self.rear.close()

    def _run(self) -> None:
        while not self.stopping.is_set() and time.monotonic() < self.ends:
            now = time.monotonic()
            wait = 0.01 if not self.waiting else max(0.0, min(0.01, self.waiting[0].due - now))
            ready, _, _ = select.select([self.front, self.rear], [], [], wait)
            for sock in ready:
                self._receive(sock)
            self._release(time.monotonic())

    def _receive(self, sock: socket.socket) -> None:
        for _ in range(256):
            try:
                data, sender = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # an ICMP error for an earlier send: nobody listens there yet
                continue
            if sock is self.front:
                self.sender = sender
                self._admit(OUT, data)
            elif sender == self.target:
                self._admit(BACK, data)

    def _admit(self, direction: str, data: bytes) -> None:
        """Draw the datagram's fate and hold its copies until they are due."""
        if self.watch is not None:
            self.watch(direction, data)
        counts, draw, now = self.counts[direction], self.random[direction], time.monotonic()
        lost, twice, late = draw.random(), draw.random(), draw.random()
        with self.lock:
            faults, dark = self.faults[direction], now < self.dark_until
        counts.received += 1
        if dark:
            counts.blacked_out += 1
            return
        if lost < faults.loss:
            counts.lost += 1
            return
        copies = 2 if twice < faults.duplicate else 1
        counts.duplicated += copies - 1
        delay = faults.delay_s
        if late < faults.reorder:
            counts.held += 1
            delay += faults.hold_s
        for _ in range(copies):
            if len(self.waiting) >= MAX_HELD:
                counts.overflow += 1
                continue
            self.order += 1
            heapq.heappush(self.waiting, _Held(now + delay, self.order, direction, data))

    def _release(self, now: float) -> None:
        while self.waiting and self.waiting[0].due <= now:
            held = heapq.heappop(self.waiting)
            sock, to = (self.rear, self.target) if held.direction == OUT else (self.front, self.sender)
            if to is None:
                continue
            try:
                sock.sendto(held.data, to)
                self.counts[held.direction].sent += 1
            except OSError:  # nobody listening yet: UDP is best effort
                pass


def main() -> None:
    parser = argparse.ArgumentParser(description="A lossy UDP relay on loopback towards TARGET_PORT.")
    parser.add_argument("target_port", type=int)
    parser.add_argument("--port", type=int, default=0, help="where the udpout end sends (0: any free port)")
    parser.add_argument("--loss", type=float, default=0.0)
    parser.add_argument("--duplicate", type=float, default=0.0)
    parser.add_argument("--delay-ms", type=float, default=0.0)
    parser.add_argument("--reorder", type=float, default=0.0)
    parser.add_argument("--hold-ms", type=float, default=150.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=600.0, help="stop after this long")
    args = parser.parse_args()
    faults = Faults(loss=args.loss, duplicate=args.duplicate, delay_s=args.delay_ms / 1e3,
                    reorder=args.reorder, hold_s=args.hold_ms / 1e3)  # fmt: skip
    with Relay(args.target_port, faults, seed=args.seed, lifetime_s=args.seconds, port=args.port) as relay:
        print(f"relaying 127.0.0.1:{relay.port} -> 127.0.0.1:{args.target_port}", flush=True)
        with contextlib.suppress(KeyboardInterrupt):
            relay.thread.join(timeout=args.seconds)
        print({direction: vars(counts) for direction, counts in relay.counts.items()})


if __name__ == "__main__":
    main()
