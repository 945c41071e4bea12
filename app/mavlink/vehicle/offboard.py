"""The companion's controls (SET_ACTUATOR_CONTROL_TARGET), the vehicle's offboard input.

Each control arrives normalised by its bound magnitude and stamped with the `time_usec` of the
state it answers; only the companion link may send them, and a non-finite one is dropped. The
arming machine judges its timing (awaited, held for the period, or stale); the drops are counted
on the link they came from, the latencies in the episode.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.mavlink.link import Endpoint, Handler
from tpfc.app.mavlink.vehicle.arming import Arming, Verdict
from tpfc.app.mavlink.vehicle.params import Params
from tpfc.app.mavlink.vehicle.recorder import EpisodeRecorder


class ControlInput:
    """Turns the companion's messages into controls; `step` advances the world with one (lockstep)."""

    def __init__(
        self,
        companion: Endpoint,
        params: Params,
        arming: Arming,
        recorder: EpisodeRecorder,
        step: Callable[[np.ndarray], None],
    ) -> None:
        self.companion, self.params, self.arming, self.recorder, self.step = (
            companion, params, arming, recorder, step
        )  # fmt: skip

    def handlers(self) -> dict[str, Handler]:
        return {"SET_ACTUATOR_CONTROL_TARGET": self._on_set_actuator_control_target}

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
