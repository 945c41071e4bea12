"""The companion's side of the link: a client of one MAVLink vehicle, with no policy in it.

It pumps the link (its own heartbeat and PLAN_REV every second; the vehicle's armed state,
scenario and configuration revision from what it hears), keeps the rest for the code that waits
on it, holds back what it says (STATUSTEXT) until the vehicle has been heard (a listening link
has nobody to send to before), and
asks with retries for what it needs: the parameter table, the goal (GPS_GLOBAL_ORIGIN and the
mission's last waypoint). A command addressed to the companion (a GCS's, routed by the vehicle)
is answered here: it takes none but a request for its heartbeat.
"""

from __future__ import annotations

import select
import time
from collections import deque
from collections.abc import Callable, Iterator

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.domain.vehicles import VehicleKind
from tpfc.app.mavlink import scenario_id
from tpfc.app.mavlink.frames import Origin
from tpfc.app.mavlink.link import COMPANION_ID, VEHICLE_ID, Announcer, Link
from tpfc.app.mavlink.telemetry import waypoint_goal

VEHICLE, ME = VEHICLE_ID, COMPANION_ID
RETRY_S = 0.5
INBOX = 2000  # messages kept for the waiting code; older ones make way (telemetry, mostly)
PARAMS_TIMEOUT_S = 10.0


class LinkTimeoutError(RuntimeError):
    """The vehicle did not answer in time."""


class VehicleClient:
    """What the companion knows of the vehicle, and the requests it makes of it."""

    def __init__(self, link: Link, quiet: bool = False) -> None:
        self.link = link
        self.say = Announcer(self._tell, "tpfc control", quiet)
        self.untold: list[mavlink.MAVLink_message] = []  # said before the vehicle was heard
        self.inbox: deque[mavlink.MAVLink_message] = deque(maxlen=INBOX)
        self.armed, self.seen, self.cfg_rev = False, -np.inf, -1  # cfg_rev −1: no heartbeat yet
        self.scenario: dict[str, int] = {}  # the vehicle's SCN_SHAPE and SCN_HASH
        self.plan_rev = 0  # the configuration revision planned for, as PLAN_REV tells the vehicle
        self.next_heartbeat = 0.0

    def _tell(self, msg: mavlink.MAVLink_message) -> None:
        """Send now if the link has somebody to send to, else once the vehicle has been heard."""
        if self.link.peer is None:
            self.untold.append(msg)
        else:
            self.link.send(msg)

    def silent_s(self) -> float:
        """Seconds since the vehicle was last heard."""
        return time.monotonic() - self.seen

    def pump(self, timeout: float) -> None:
        """Wait up to `timeout` for messages; keep the vehicle's status, queue the rest."""
        now = time.monotonic()
        if now >= self.next_heartbeat:
            self.next_heartbeat = now + 1.0
            self.link.mav.heartbeat_send(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                mavlink.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mavlink.MAV_STATE_ACTIVE,
            )
            self._send_plan_rev()
        ready, _, _ = select.select([self.link], [], [], max(0.0, min(timeout, self.next_heartbeat - now)))
        if not ready:
            return
        for msg in self.link.receive():
            if msg.get_type() == "COMMAND_LONG" and (msg.target_system, msg.target_component) == ME:
                self._answer(msg)
            if (msg.get_srcSystem(), msg.get_srcComponent()) != VEHICLE:
                continue
            kind = msg.get_type()
            self.seen = time.monotonic()
            if kind == "HEARTBEAT":
                armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if armed and not self.armed:
                    self.inbox.clear()  # a new episode: what came before it is stale
                self.armed = armed
            elif kind == "NAMED_VALUE_INT" and msg.name == "CFG_REV":
                self.cfg_rev = msg.value
            elif kind == "NAMED_VALUE_INT" and msg.name in (scenario_id.SHAPE, scenario_id.DIGEST):
                self.scenario[msg.name] = msg.value
            self.inbox.append(msg)
        if self.untold and self.link.peer is not None:
            for untold in self.untold:
                self.link.send(untold)
            self.untold.clear()

    def drain(self) -> Iterator[mavlink.MAVLink_message]:
        """The queued messages, oldest first, each taken off the queue."""
        while self.inbox:
            yield self.inbox.popleft()

    def _answer(self, msg: mavlink.MAVLink_message) -> None:
        heartbeat = (
            msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE and msg.param1 == mavlink.MAVLINK_MSG_ID_HEARTBEAT
        )
        if heartbeat:
            self.next_heartbeat = 0.0
        result = mavlink.MAV_RESULT_ACCEPTED if heartbeat else mavlink.MAV_RESULT_UNSUPPORTED
        self.link.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def _send_plan_rev(self) -> None:
        self.link.mav.named_value_int_send(0, b"PLAN_REV", self.plan_rev)

    def planned(self, rev: int) -> None:
        """Tell the vehicle the configuration revision the companion is now ready to fly."""
        self.plan_rev = rev
        self._send_plan_rev()

    def await_heartbeat(self, wait_s: float) -> None:
        """Until the vehicle's first heartbeat round (it carries the configuration revision)."""
        deadline = time.monotonic() + wait_s
        while self.cfg_rev < 0:
            if time.monotonic() > deadline:
                raise LinkTimeoutError(f"no vehicle heartbeat on {self.link.address} within {wait_s:g} s")
            self.pump(0.5)

    def await_message(
        self,
        match: Callable[[mavlink.MAVLink_message], bool],
        request: Callable[[], None],
        what: str,
        timeout: float = 10.0,
    ) -> mavlink.MAVLink_message:
        """Send `request` and wait for a matching message, re-sending every RETRY_S."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            request()
            retry = time.monotonic() + RETRY_S
            while time.monotonic() < retry:
                for msg in self.drain():
                    if match(msg):
                        return msg
                self.pump(retry - time.monotonic())
        raise LinkTimeoutError(f"the vehicle did not answer {what} within {timeout:g} s")

    def read_params(self) -> dict[str, float]:
        """The whole parameter table, as the parameter protocol has it read over a lossy link: the
        list (asked again until a value comes), then, once it has stopped, every index still missing
        by PARAM_REQUEST_READ, asked again each RETRY_S until none is."""
        params: dict[int, tuple[str, float]] = {}
        count: int | None = None
        heard = -np.inf
        deadline = time.monotonic() + PARAMS_TIMEOUT_S

        def ask() -> None:
            if count is None:
                self.link.mav.param_request_list_send(*VEHICLE)
            elif time.monotonic() - heard >= 0.9 * RETRY_S:  # the list has stopped: fill its gaps
                for missing in (i for i in range(count) if i not in params):
                    self.link.mav.param_request_read_send(*VEHICLE, b"", missing)

        while count is None or len(params) < count:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise LinkTimeoutError(
                    f"the vehicle did not send its parameter table within {PARAMS_TIMEOUT_S:g} s"
                )
            msg = self.await_message(lambda m: m.get_type() == "PARAM_VALUE", ask, "PARAM_VALUE", remaining)
            params[msg.param_index] = (msg.param_id, float(msg.param_value))
            count, heard = msg.param_count, time.monotonic()
        return dict(params.values())

    def read_goal(self, default: np.ndarray, kind: VehicleKind) -> np.ndarray:
        """The goal the vehicle serves (its mission's last waypoint), or `default` if it has none."""
        o = self.await_message(
            lambda m: m.get_type() == "GPS_GLOBAL_ORIGIN",
            lambda: self.link.mav.command_long_send(
                *VEHICLE, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
                0, 0, 0, 0, 0, 0,
            ),
            "GPS_GLOBAL_ORIGIN",
        )  # fmt: skip
        origin = Origin.from_ints(o.latitude, o.longitude, o.altitude)
        count = self.await_message(
            lambda m: m.get_type() == "MISSION_COUNT",
            lambda: self.link.mav.mission_request_list_send(*VEHICLE, mavlink.MAV_MISSION_TYPE_MISSION),
            "MISSION_REQUEST_LIST",
        ).count
        if count == 0:
            return default.copy()
        last = count - 1
        item = self.await_message(
            lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq == last,
            lambda: self.link.mav.mission_request_int_send(*VEHICLE, last, mavlink.MAV_MISSION_TYPE_MISSION),
            "MISSION_REQUEST_INT",
        )
        self.link.mav.mission_ack_send(
            *VEHICLE, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION
        )
        return waypoint_goal(default, kind, item, origin)

    def arm(self) -> None:
        """Ask the vehicle to arm, right after a heartbeat (it arms only with a companion it has heard)."""
        self.next_heartbeat = 0.0
        self.pump(0.0)
        self.link.mav.command_long_send(
            *VEHICLE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )

    def send_controls(self, time_us: int, normalised: np.ndarray) -> None:
        """SET_ACTUATOR_CONTROL_TARGET answering the state stamped `time_us` (controls in [−1, 1])."""
        controls = np.zeros(8)
        controls[: len(normalised)] = normalised
        self.link.mav.set_actuator_control_target_send(time_us, 0, *VEHICLE, controls.tolist())

    def send_cost_fraction(self, time_us: int, value: float) -> None:
        self.link.mav.named_value_float_send(time_us // 1000 & 0xFFFFFFFF, b"COST_FRAC", value)
