"""The pre-arm check: arming waits for a companion that is alive and has planned for the vehicle's
current goal and planning parameters.

The vehicle counts its configuration revision (CFG_REV, in every heartbeat round); the companion
answers with the revision it has planned for (PLAN_REV). A changed goal or planning parameter
bumps the revision, so a companion that planned for the old one cannot fly the new one.
"""

from __future__ import annotations

import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.mavlink.link import Endpoint, Handler
from tpfc.app.mavlink.vehicle.arming import Clock

COMPANION_SILENCE_S = 3.0  # no companion heartbeat this long → arming refused


class PrearmCheck:
    """What the companion link says about the companion: when it was heard, what it planned for."""

    def __init__(self, companion: Endpoint, clock: Clock) -> None:
        self.companion, self.clock = companion, clock
        # counted from the boot time, so a restarted vehicle never repeats a revision an old
        # companion planned for
        self.cfg_rev = int(time.time()) % 2**30
        self.plan_rev = 0  # the revision the companion says it has planned for
        self.companion_seen = -np.inf

    def handlers(self) -> dict[str, Handler]:
        return {"HEARTBEAT": self._on_heartbeat, "NAMED_VALUE_INT": self._on_named_value_int}

    def reconfigured(self) -> None:
        """The goal or a planning parameter changed: the companion must plan again before arming."""
        self.cfg_rev += 1

    def problem(self) -> str | None:
        """Why arming must be refused now; None if it may go ahead."""
        silent = self.clock() - self.companion_seen
        if silent > COMPANION_SILENCE_S:
            return "no companion yet" if np.isinf(silent) else f"companion silent {silent:.0f} s (planning?)"
        if self.plan_rev != self.cfg_rev:
            return "companion has not planned for this goal"
        return None

    def _on_heartbeat(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        if link is self.companion:
            self.companion_seen = self.clock()

    def _on_named_value_int(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        if link is self.companion and msg.name == "PLAN_REV":
            self.plan_rev = msg.value
