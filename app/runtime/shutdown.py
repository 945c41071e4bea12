"""One way to stop for SIGINT and SIGTERM: an exception raised where the process is.

systemd and docker stop a service with SIGTERM, a terminal with SIGINT; both become `Interrupted`
(a KeyboardInterrupt, so every `except KeyboardInterrupt` that records the episode in progress
sees both), and the exit status is 128 + the signal's number (130, 143) as a shell reports it.
A second signal while the first is being handled is ignored, and a signal that arrives while a
record is being written (`held`) waits until it is written, so no record is left half done: the
signal is blocked there, and one that had already arrived (the interpreter runs Python handlers
between bytecodes, so its handler can fall due inside the block) is raised when the block ends.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)

_holding = 0  # how many `held` blocks are open
_pending: list[int] = []  # a signal that fell due inside one, raised when the last closes


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def status(self) -> int:
        return 128 + self.signum


def signal_name(err: KeyboardInterrupt) -> str:
    """SIGTERM or SIGINT (a plain KeyboardInterrupt is Ctrl-C's)."""
    return err.name if isinstance(err, Interrupted) else "SIGINT"


def exit_status(err: KeyboardInterrupt) -> int:
    """130 for a plain Ctrl-C, 128 + the signal for `Interrupted`."""
    return err.status if isinstance(err, Interrupted) else 128 + signal.SIGINT


@contextlib.contextmanager
def held() -> Iterator[None]:
    """SIGINT and SIGTERM wait (blocked, not lost) until the block is done; then the one that came
    is raised, in place of any error the block raised (which stays its `__context__`): the process
    still exits 128 + the signal. Main thread only, as Python's signal handlers are."""
    global _holding
    _holding += 1
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
        _holding -= 1
        if _holding == 0 and _pending:
            raise Interrupted(_pending.pop())


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """While inside, SIGINT and SIGTERM raise `Interrupted` (once; later ones are ignored)."""

    def stop(signum: int, frame: FrameType | None) -> None:
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        if _holding:
            _pending[:] = [signum]
            return
        raise Interrupted(signum)

    previous = {s: signal.signal(s, stop) for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
