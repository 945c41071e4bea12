"""The vehicle's arming and failsafe state machine, on an injected clock.

When to step, when to wait for the companion, when to ask it again and when to give up on it
are decisions of time alone, so they live here, apart from sockets and physics, and are tested
with a fake clock. The vehicle asks `tick()` what to do now and tells the machine what happened
(a state sent, a control received); the machine never steps the world itself.

UDP loses datagrams, so in lockstep a state or its control may never arrive: every CTL_RETRY
seconds without the control the vehicle re-sends the state it waits on (the companion answers a
state it has answered with the same control), while FS_TIMEOUT still counts from the first send.

    DISARMED ─arm→ ARMED ─no control for FS_TIMEOUT, or NAV_LAND→ FAILSAFE_STOP       (ground)
                                                                  FAILSAFE_HOVER ─HOVER_S→ FAILSAFE_LAND
    any armed state ─disarm (episode over, command, stopped, landed, diverged)→ DISARMED
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from tpfc.app.mavlink.vehicle.failsafe import HOVER_S, STOP_S

Clock = Callable[[], float]  # monotonic seconds
FRESH_PERIODS = 1.5  # real time: a control this many periods old still drives the next step
# CTL_RETRY's default: well above a state's round trip to its control on loopback or a LAN, tail
# included (a lost datagram is what it waits for, not a slow answer), and so far under the
# default FS_TIMEOUT (3 s) that some thirty re-sends fit in before the failsafe
RETRY_S = 0.1


class ArmState(Enum):
    DISARMED = "disarmed"
    ARMED = "armed"
    FAILSAFE_STOP = "failsafe: stopping"
    FAILSAFE_HOVER = "failsafe: hovering"
    FAILSAFE_LAND = "failsafe: landing"


FAILSAFE_STATES = frozenset({ArmState.FAILSAFE_STOP, ArmState.FAILSAFE_HOVER, ArmState.FAILSAFE_LAND})


class Cause(Enum):
    """Why the vehicle flies itself; the word its announcements start with."""

    FAILSAFE = "failsafe"  # the companion fell silent
    LANDING = "landing"  # NAV_LAND was commanded


class Do(Enum):
    """What the vehicle must do at a tick."""

    WAIT = "nothing yet"
    SEND_STATE = "send the paced state now"
    RESEND_STATE = "lockstep: re-send the state whose control has not come"
    CONTROL = "step with the companion's latest control"
    STOP = "step with the ground vehicle stopped"
    HOVER = "step holding a level hover"
    LAND = "step descending"
    FAILSAFE = "announce the failsafe just entered"


_HOLDS = {ArmState.FAILSAFE_STOP: Do.STOP, ArmState.FAILSAFE_HOVER: Do.HOVER, ArmState.FAILSAFE_LAND: Do.LAND}


class Verdict(Enum):
    IGNORED = "not armed, or in failsafe: no control counts"
    STALE = "not for the state awaiting a control"
    STEP = "lockstep: the awaited control, to step with now"
    HELD = "real time: kept for the coming period"


@dataclass(frozen=True)
class ControlVerdict:
    verdict: Verdict
    latency_s: float | None = None  # since the state it answers was sent, if it answers the newest


class Arming:
    """Arming, lockstep or real-time stepping, and the failsafe, as explicit states and times."""

    def __init__(
        self,
        clock: Clock,
        *,
        dt: float,
        nu: int,
        airborne: bool,
        lockstep: bool,
        speed: float | None,
        timeout: Callable[[], float],
        retry: Callable[[], float] = lambda: RETRY_S,
    ) -> None:
        """`timeout` is FS_TIMEOUT and `retry` CTL_RETRY, read each time (they may change while
        armed); `speed` paces lockstep to at most that × real time (None: as fast as the
        companion answers)."""
        self.clock, self.dt, self.dt_us, self.nu = clock, dt, round(dt * 1e6), nu
        self.airborne, self.lockstep, self.speed, self.timeout = airborne, lockstep, speed, timeout
        self.retry = retry
        self.state = ArmState.DISARMED
        self.cause, self.why = Cause.FAILSAFE, ""
        self.armed_at = self.failsafe_since = self.state_sent_at = self.last_control_at = 0.0
        self.next_step_at = 0.0  # real time and failsafe: when the next period is due
        self.retry_at = 0.0  # lockstep: when to re-send the pending state if its control has not come
        self.pending_us: int | None = None  # time_usec of the newest state sent while armed
        self.state_due: float | None = None  # paced lockstep: when to send the next state
        self.latest_u = np.zeros(nu)

    @property
    def armed(self) -> bool:
        return self.state is not ArmState.DISARMED

    def armed_now(self) -> bool:
        """`armed` as a callable, for the services that ask when a message arrives."""
        return self.armed

    @property
    def in_failsafe(self) -> bool:
        return self.state in FAILSAFE_STATES

    def arm(self) -> None:
        if self.armed:
            raise RuntimeError(f"arm while {self.state.value}")
        now = self.clock()
        self.state, self.armed_at = ArmState.ARMED, now
        self.last_control_at, self.next_step_at = now, now + self.dt
        self.latest_u = np.zeros(self.nu)

    def disarm(self) -> None:
        self.state, self.pending_us, self.state_due = ArmState.DISARMED, None, None

    def state_sent(self, time_us: int) -> None:
        """The state stamped `time_us` went out: in lockstep the vehicle now waits for its control."""
        self.pending_us, self.state_sent_at, self.state_due = time_us, self.clock(), None
        self.retry_at = self.state_sent_at + self.retry()

    def schedule_state(self, k: int) -> bool:
        """After step k: True to send its state now; False if paced lockstep holds it back until
        `tick` says SEND_STATE (k periods after arming, at `speed` × real time)."""
        if self.lockstep and self.speed is not None:
            self.state_due = self.armed_at + k * self.dt / self.speed
            return False
        return True

    def control(self, time_us: int, u: np.ndarray) -> ControlVerdict:
        """A control stamped with the `time_usec` of the state it answers. In real time it may
        answer the newest state or the one before (it was computed while the next was sent)."""
        if self.state is not ArmState.ARMED:
            return ControlVerdict(Verdict.IGNORED)
        now = self.clock()
        latency = now - self.state_sent_at if time_us == self.pending_us else None
        if self.lockstep:
            if latency is None:
                return ControlVerdict(Verdict.STALE)
            self.pending_us = None
            return ControlVerdict(Verdict.STEP, latency)
        if self.pending_us is not None and time_us in (self.pending_us, self.pending_us - self.dt_us):
            self.latest_u, self.last_control_at = u, now
            return ControlVerdict(Verdict.HELD, latency)
        return ControlVerdict(Verdict.STALE)

    def enter_failsafe(self, why: str, cause: Cause = Cause.FAILSAFE) -> None:
        """Take over: stop a ground vehicle, hover then land an airborne one, from now on."""
        if self.state is not ArmState.ARMED:
            raise RuntimeError(f"failsafe while {self.state.value}")
        self.state = ArmState.FAILSAFE_HOVER if self.airborne else ArmState.FAILSAFE_STOP
        self.cause, self.why = cause, why
        self.failsafe_since = self.next_step_at = self.clock()

    def deadline(self) -> float:
        """When `tick` next has something to do (armed; the loop's select waits until then)."""
        if self.in_failsafe or not self.lockstep:
            return self.next_step_at
        if self.state_due is not None:
            return self.state_due
        failsafe_at = self.state_sent_at + self.timeout()
        return failsafe_at if self.pending_us is None else min(failsafe_at, self.retry_at)

    def tick(self) -> Do:
        now = self.clock()
        if not self.armed:
            return Do.WAIT
        if self.in_failsafe:
            return self._failsafe_tick(now)
        timeout = self.timeout()
        if self.lockstep:
            if self.state_due is not None:
                return Do.SEND_STATE if now >= self.state_due else Do.WAIT
            if now - self.state_sent_at > timeout:
                self.enter_failsafe(f"no control for {timeout:g} s")
                return Do.FAILSAFE
            if self.pending_us is not None and now >= self.retry_at:
                self.retry_at = now + self.retry()
                return Do.RESEND_STATE
            return Do.WAIT
        if now < self.next_step_at:
            return Do.WAIT
        if now - self.last_control_at > timeout:
            self.enter_failsafe(f"no control for {timeout:g} s")
            return Do.FAILSAFE
        self.next_step_at += self.dt
        if now - self.last_control_at <= FRESH_PERIODS * self.dt:
            return Do.CONTROL
        return Do.HOVER if self.airborne else Do.STOP  # never a stale torque

    def _failsafe_tick(self, now: float) -> Do:
        """One period of the failsafe on the wall clock; the hover turns into a landing after HOVER_S."""
        if now < self.next_step_at:
            return Do.WAIT
        self.next_step_at = max(self.next_step_at + self.dt, now)
        if self.state is ArmState.FAILSAFE_HOVER and now - self.failsafe_since >= HOVER_S:
            self.state = ArmState.FAILSAFE_LAND
        return _HOLDS[self.state]

    def failsafe_over(self, landed: bool) -> str | None:
        """After a failsafe period: "landed" or "stopped" once the vehicle may disarm, else None."""
        if self.state is ArmState.FAILSAFE_LAND and landed:
            return "landed"
        if self.state is ArmState.FAILSAFE_STOP and self.clock() - self.failsafe_since >= STOP_S:
            return "stopped"
        return None
