"""Stand-ins for the vehicle's surroundings in socket-free tests: a clock that moves when told, a
link that keeps what it is given, and messages as they arrive from a given sender."""

from __future__ import annotations

from collections import Counter

from pymavlink.dialects.v20 import common as mavlink

GCS = (255, 190)
COMPANION = (1, 191)


class FakeClock:
    """Monotonic seconds that move only when the test says so."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t

    def advance(self, seconds: float) -> None:
        self.t += seconds


class FakeLink:
    """A link that keeps what it is given: messages sent, raw bytes forwarded, drop counters."""

    def __init__(self) -> None:
        self.sent: list[mavlink.MAVLink_message] = []
        self.raw: list[bytes] = []
        self.dropped: Counter[str] = Counter()
        self.received = 0

    def send(self, msg: mavlink.MAVLink_message, keep: bool = True) -> None:
        self.sent.append(msg)

    def write(self, buf: bytes) -> None:
        self.raw.append(bytes(buf))

    def of(self, kind: str) -> list[mavlink.MAVLink_message]:
        return [m for m in self.sent if m.get_type() == kind]

    def texts(self) -> list[str]:
        return [m.text for m in self.of("STATUSTEXT")]


def sent_by(msg: mavlink.MAVLink_message, source: tuple[int, int] = GCS) -> mavlink.MAVLink_message:
    """`msg` as it arrives from `source` (packing gives it the header a parsed message has)."""
    msg.pack(mavlink.MAVLink(None, *source))
    return msg


def command(cmd: int, *params: float, target: tuple[int, int] = (1, 1)) -> mavlink.MAVLink_message:
    p = [*params, *[0.0] * (7 - len(params))]
    return sent_by(mavlink.MAVLink_command_long_message(*target, cmd, 0, *p))
