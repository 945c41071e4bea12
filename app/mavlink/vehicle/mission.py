"""The mission protocol over the vehicle's goal: one waypoint, uploaded and downloaded.

Uploads follow MAVLink's mission protocol (MISSION_COUNT, then each MISSION_ITEM_INT asked for
in order, then MISSION_ACK); the last item is the goal. The goal is kept as it will be served
back (a GLOBAL_RELATIVE_ALT_INT waypoint at the vehicle's origin), so a companion that downloads
it decodes the very same numbers.

On a lossy link the protocol's retries apply on the vehicle's side of an upload: an item asked
for and not received within ITEM_TIMEOUT_S is asked for again, up to MAX_RETRIES times, then the
upload is cancelled (MISSION_ACK OPERATION_CANCELLED) and the goal stays as it was; an uploader
that lost the final MISSION_ACK sends the last item again, and gets the same ACK again (the goal
is not set twice). Downloads are the downloader's to retry: every request is answered.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.domain.scenarios import Scenario, with_overrides
from tpfc.app.domain.vehicles import vehicle_kind
from tpfc.app.mavlink.frames import Origin
from tpfc.app.mavlink.link import Announce, Endpoint, Handler
from tpfc.app.mavlink.telemetry import goal_item, waypoint_goal

MAX_MISSION_ITEMS = 64  # the goal is one waypoint; longer uploads are refused, not stored
ITEM_TIMEOUT_S = 0.25  # the mission protocol's timeout for an item asked for
MAX_RETRIES = 5  # the mission protocol's: then the upload is cancelled
ACK_KEPT_S = 5.0  # how long the last item of a finished upload is answered with its ACK again


@dataclass
class Upload:
    """A mission upload in progress (the mission protocol sends items one by one, in order)."""

    link: Endpoint
    peer: tuple[int, int]  # the uploader's (system, component)
    count: int
    asked: float  # when the item `next_seq` was last asked for (the clock's seconds)
    next_seq: int = 0
    retries: int = 0


@dataclass(frozen=True)
class Finished:
    """The last upload's end: the ACK its last item got, for an uploader that did not hear it."""

    link: Endpoint
    peer: tuple[int, int]
    last_seq: int
    result: int
    at: float


class MissionServer:
    """The goal and its mission protocol; `armed` says whether changes are allowed now, `changed`
    is told when the goal changes (the companion must plan again), `clock` gives monotonic seconds."""

    def __init__(
        self,
        sc: Scenario,
        origin: Origin,
        announce: Announce,
        changed: Callable[[], None],
        armed: Callable[[], bool],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.sc, self.origin, self.announce, self.changed, self.armed = sc, origin, announce, changed, armed
        self.clock = clock
        self.kind = vehicle_kind(sc.problem.model.name)
        self.goal = sc.problem.cost.goal.copy()
        self.upload: Upload | None = None
        self.finished: Finished | None = None

    def handlers(self) -> dict[str, Handler]:
        """The messages this server answers, for the vehicle's router."""
        return {
            "MISSION_COUNT": self._on_mission_count,
            "MISSION_ITEM_INT": self._on_mission_item_int,
            "MISSION_REQUEST_LIST": self._on_mission_request_list,
            "MISSION_REQUEST_INT": self._on_mission_request_int,
            "MISSION_REQUEST": self._on_mission_request_int,  # MAVLink 1 GCSes ask so; answered INT
            "MISSION_CLEAR_ALL": self._on_mission_clear_all,
        }

    def tick(self) -> None:
        """Ask again for the item an upload waits on, or cancel the upload after MAX_RETRIES."""
        up, now = self.upload, self.clock()
        if up is None or now - up.asked < ITEM_TIMEOUT_S:
            return
        if up.retries >= MAX_RETRIES:
            self.upload = None
            return self._send_ack(up.link, up.peer, mavlink.MAV_MISSION_OPERATION_CANCELLED)
        up.retries += 1
        self._ask(up)

    def _ask(self, up: Upload) -> None:
        up.asked = self.clock()
        up.link.send(mavlink.MAVLink_mission_request_int_message(*up.peer, up.next_seq, 0))

    def _mission_ack(self, link: Endpoint, msg: mavlink.MAVLink_message, result: int) -> None:
        kind = getattr(msg, "mission_type", mavlink.MAV_MISSION_TYPE_MISSION)
        self._send_ack(link, (msg.get_srcSystem(), msg.get_srcComponent()), result, kind)

    def _send_ack(
        self, link: Endpoint, peer: tuple[int, int], result: int, kind: int = mavlink.MAV_MISSION_TYPE_MISSION
    ) -> None:
        link.send(mavlink.MAVLink_mission_ack_message(*peer, result, kind))

    def _on_mission_count(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        if msg.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            return self._mission_ack(link, msg, mavlink.MAV_MISSION_UNSUPPORTED)
        if self.armed():
            self.announce("mission refused: armed", mavlink.MAV_SEVERITY_WARNING)
            return self._mission_ack(link, msg, mavlink.MAV_MISSION_DENIED)
        if msg.count == 0:  # the protocol's empty upload: no mission, so the scenario's goal
            return self._on_mission_clear_all(link, msg)
        if msg.count > MAX_MISSION_ITEMS:
            return self._mission_ack(link, msg, mavlink.MAV_MISSION_NO_SPACE)
        self.upload = Upload(link, (msg.get_srcSystem(), msg.get_srcComponent()), msg.count, self.clock())
        self.finished = None
        self._ask(self.upload)

    def _on_mission_item_int(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        """Items in order, as the mission protocol has them; the last one is the goal."""
        up = self.upload
        if up is None or up.link is not link:
            return self._answer_again(link, msg)  # not part of an upload in progress
        if msg.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            self.upload = None
            return
        if self.armed():
            self.upload = None
            return self._mission_ack(link, msg, mavlink.MAV_MISSION_DENIED)
        if msg.seq != up.next_seq:  # out of order: dropped, and the awaited item asked for again
            return self._ask(up)
        up.next_seq, up.retries = up.next_seq + 1, 0
        if up.next_seq < up.count:
            return self._ask(up)
        self.upload = None
        result = self._set_goal(msg)
        self.finished = Finished(link, up.peer, msg.seq, result, self.clock())
        self._mission_ack(link, msg, result)
        if result == mavlink.MAV_MISSION_ACCEPTED:
            self.announce(f"goal set: {', '.join(f'{v:.2f}' for v in self.goal[: self.kind.position_dims])}")

    def _answer_again(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        """The last item of the upload just finished, sent again: its ACK was lost, so send it again."""
        done = self.finished
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        if done is None or (done.link, done.peer, done.last_seq) != (link, sender, msg.seq):
            return  # another link's or another uploader's upload stays untouched
        if self.clock() - done.at <= ACK_KEPT_S:
            self._mission_ack(link, msg, done.result)

    def _set_goal(self, item: mavlink.MAVLink_message) -> int:
        """The goal of an upload's last item, if it is usable; the MISSION_ACK result."""
        try:
            goal = self._goal_of(item)
        except ValueError as err:
            reason = str(err).replace(f"{self.sc.path}: ", "")
            self.announce(f"mission refused: {reason}", mavlink.MAV_SEVERITY_WARNING)
            return mavlink.MAV_MISSION_INVALID
        self.goal = goal
        self.changed()
        return mavlink.MAV_MISSION_ACCEPTED

    def _goal_of(self, item: mavlink.MAVLink_message) -> np.ndarray:
        """The goal of an uploaded waypoint, as the vehicle will serve it back: the companion
        decodes that item with the same origin, so both ends hold the very same goal."""
        base = self.sc.problem.cost.goal
        uploaded = waypoint_goal(base, self.kind, item, self.origin)
        goal = waypoint_goal(base, self.kind, self._served_item(uploaded), self.origin)
        with_overrides(self.sc, goal=goal)  # raises ScenarioError if the goal lies inside an obstacle
        return goal

    def _served_item(self, goal: np.ndarray) -> mavlink.MAVLink_message:
        d = self.kind.position_dims
        enu = np.zeros(3)
        enu[:d] = goal[:d]
        return goal_item(enu, float(goal[self.kind.yaw_index]), self.origin)

    def _on_mission_request_list(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        count = 1 if msg.mission_type == mavlink.MAV_MISSION_TYPE_MISSION else 0
        link.send(
            mavlink.MAVLink_mission_count_message(
                msg.get_srcSystem(), msg.get_srcComponent(), count, msg.mission_type
            )
        )

    def _on_mission_request_int(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        if msg.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            return self._mission_ack(link, msg, mavlink.MAV_MISSION_UNSUPPORTED)
        if msg.seq != 0:
            return self._mission_ack(link, msg, mavlink.MAV_MISSION_INVALID_SEQUENCE)
        item = self._served_item(self.goal)
        item.target_system, item.target_component = msg.get_srcSystem(), msg.get_srcComponent()
        link.send(item)

    def _on_mission_clear_all(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        if msg.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:  # no fence or rally points to clear
            return self._mission_ack(link, msg, mavlink.MAV_MISSION_ACCEPTED)
        if self.armed():
            return self._mission_ack(link, msg, mavlink.MAV_MISSION_DENIED)
        if not np.array_equal(self.goal, self.sc.problem.cost.goal):
            self.goal = self.sc.problem.cost.goal.copy()
            self.changed()
            self.announce("goal cleared: the scenario's")
        self._mission_ack(link, msg, mavlink.MAV_MISSION_ACCEPTED)
