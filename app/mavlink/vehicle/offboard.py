"""The offboard exchange with the companion: the state out (DEBUG_FLOAT_ARRAY `tpfc_x`), its
controls in (SET_ACTUATOR_CONTROL_TARGET).

Each control arrives normalised by its bound magnitude and stamped with the `time_usec` of the
state it answers; only the companion link may send them, and a non-finite one is dropped. The
arming machine judges its timing (awaited, held for the period, or stale: a control for an older
state than the one awaited, a duplicate, one that came after its state's retry was answered);
the drops are counted on the link they came from, the latencies and retries in the episode.

A lockstep vehicle waits on its state's control, so when the machine says the control is late
the same state goes out again, to the companion alone; before the episode's first step the armed
HEARTBEAT goes with it, since a companion that lost that one does not know an episode began.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.mavlink.link import Endpoint, Handler
from tpfc.app.mavlink.telemetry import Snapshot, state_array
from tpfc.app.mavlink.vehicle.arming import Arming, Verdict
from tpfc.app.mavlink.vehicle.params import Params
from tpfc.app.mavlink.vehicle.recorder import EpisodeRecorder


class Offboard:
    """Sends the states, turns the companion's messages into controls; `step` advances the world
    with one (lockstep); `heartbeat` is the vehicle's HEARTBEAT now."""

    def __init__(
        self,
        *,
        companion: Endpoint,
        broadcast: Callable[[mavlink.MAVLink_message], None],
        heartbeat: Callable[[], mavlink.MAVLink_message],
        params: Params,
        arming: Arming,
        recorder: EpisodeRecorder,
        step: Callable[[np.ndarray], None],
    ) -> None:
        self.companion, self.broadcast, self.heartbeat = companion, broadcast, heartbeat
        self.params, self.arming, self.recorder, self.step = params, arming, recorder, step
        self.state: mavlink.MAVLink_message | None = None  # the state sent last

    def handlers(self) -> dict[str, Handler]:
        return {"SET_ACTUATOR_CONTROL_TARGET": self._on_set_actuator_control_target}

    def send_state(self, snap: Snapshot) -> None:
        """The model state, to both links: in lockstep the vehicle now waits for its control."""
        self.state = state_array(snap)
        self.broadcast(self.state)
        self.arming.state_sent(snap.time_usec)

    def resend_state(self) -> None:
        """The awaited state again (it or its control was lost), counted in the episode."""
        assert self.state is not None, "a state is awaited only once one was sent"
        if self.recorder.steps == 0:
            self.companion.send(self.heartbeat())
        self.companion.send(self.state)
        self.recorder.episode.retries += 1

    def _on_set_actuator_control_target(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        if link is not self.companion:
            link.dropped["control_not_from_companion"] += 1
            return
        c = np.asarray(msg.controls[: self.params.nu], dtype=float)
        if not np.all(np.isfinite(c)):
            link.dropped["bad_control"] += 1
            return
        lo, hi = self.params.bounds()
        u = np.clip(c, -1.0, 1.0) * np.maximum(np.abs(lo), np.abs(hi))
        verdict = self.arming.control(msg.time_usec, u)
        if verdict.latency_s is not None:
            self.recorder.episode.latencies.append(verdict.latency_s)
        if verdict.verdict is Verdict.STALE:
            link.dropped["stale_control"] += 1
        elif verdict.verdict is Verdict.STEP:
            self.step(u)
