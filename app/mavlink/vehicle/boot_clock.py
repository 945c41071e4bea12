"""The vehicle's one clock for every time field it sends; TIMESYNC and PING answered on it.

Armed, time is simulation time (so a lockstep episode sends the same stamps however fast it
runs); disarmed, it runs on with the monotonic clock from where the episode left it. It never
goes back, so a ground station that watches `time_boot_ms` (MAVProxy says "Time has wrapped"
when it falls 30 s) sees one clock, whatever mix of episodes and idle time the vehicle served.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.mavlink.link import Endpoint, Handler
from tpfc.app.mavlink.vehicle.arming import Clock


class BootClock:
    """µs since the vehicle started, on simulation time while armed and `clock` otherwise."""

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.base_us, self.base_s = 0, clock()
        self.sim_us: int | None = None  # armed: simulation µs since arming

    def now_us(self) -> int:
        if self.sim_us is not None:
            return self.base_us + self.sim_us
        return self.base_us + round((self.clock() - self.base_s) * 1e6)

    def arm(self) -> None:
        """From now on the clock moves only with the simulation."""
        self.base_us, self.sim_us = self.now_us(), 0

    def advance(self, us: int) -> None:
        if self.sim_us is None:
            raise RuntimeError("simulation time advances only while armed")
        self.sim_us += us

    def disarm(self) -> None:
        """From now on the clock runs with `clock` again, from where the simulation left it."""
        self.base_us, self.base_s, self.sim_us = self.now_us(), self.clock(), None

    def handlers(self) -> dict[str, Handler]:
        return {"TIMESYNC": self._on_timesync, "PING": self._on_ping}

    def _on_timesync(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        """A request (tc1 = 0) is answered as PX4 does: our time in ns, their stamp echoed."""
        if msg.tc1 == 0:
            link.send(mavlink.MAVLink_timesync_message(self.now_us() * 1000, msg.ts1))

    def _on_ping(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        """A ping to everybody (MAVSDK's, every 5 s) is echoed to its sender, for its latency."""
        if (msg.target_system, msg.target_component) == (0, 0):
            sender = msg.get_srcSystem(), msg.get_srcComponent()
            link.send(mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, *sender))
