"""`tpfc control`: a policy in its own process that flies a vehicle through MAVLink alone.

It waits for the vehicle's heartbeat, reads its parameters (control bounds, period, replan
threshold) and its mission (the goal, with GPS_GLOBAL_ORIGIN to place it), plans, and tells the
vehicle which configuration revision it planned for (NAMED_VALUE_INT `PLAN_REV`, matching the
vehicle's `CFG_REV`; the vehicle refuses to arm otherwise). Armed, it answers every state
(DEBUG_FLOAT_ARRAY `tpfc_x`) with a SET_ACTUATOR_CONTROL_TARGET stamped with the state's
`time_usec`, each control divided by its bound magnitude, and reports its cost fraction
(NAMED_VALUE_FLOAT `COST_FRAC`) and replans (STATUSTEXT). Nothing of `physics/` is imported.
"""

from __future__ import annotations

import json
import select
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.mavlink.frames import Origin
from tpfc.app.mavlink.link import COMPANION_ID, VEHICLE_ID, Link, statustexts
from tpfc.app.mavlink.telemetry import STATE_ARRAY, waypoint_goal
from tpfc.app.methods import make_policy, scenario_guess
from tpfc.app.scenarios import Scenario, with_overrides
from tpfc.controllers.guess import GuessError
from tpfc.controllers.planner import PlanningError
from tpfc.controllers.policy import Policy

VEHICLE, ME = VEHICLE_ID, COMPANION_ID
RETRY_S = 0.5
INBOX = 2000  # messages kept for the waiting code; older ones make way (telemetry, mostly)
VEHICLE_SILENCE_S = 5.0  # no message from the vehicle this long in an episode → give up


def _snap(value: float, scenario_value: float) -> float:
    """Parameters travel as float32: one that rounds to the scenario's value is that value."""
    return float(scenario_value) if np.float32(value) == np.float32(scenario_value) else value


class LinkTimeoutError(RuntimeError):
    """The vehicle did not answer in time."""


@dataclass
class ControlOptions:
    method: str = "tpfc-active"
    arm: bool = False  # arm the vehicle once planned (the demo); otherwise a GCS arms it
    episodes: int | None = None
    out: Path | None = None  # companion-NNN.json per episode
    wait_s: float = 60.0  # for the vehicle's first heartbeat
    quiet: bool = False


class Companion:
    def __init__(self, sc: Scenario, link: Link, opts: ControlOptions) -> None:
        self.sc, self.link, self.opts = sc, link, opts
        self.inbox: deque[mavlink.MAVLink_message] = deque(maxlen=INBOX)
        self.vehicle_armed, self.vehicle_seen, self.cfg_rev = False, -np.inf, -1
        self.plan_rev, self.armed_for = 0, -1
        self.next_heartbeat = 0.0
        self.episodes_done = self.text_id = 0
        self.plans: dict[tuple[bytes, bytes, bytes, float], tuple[Scenario, Policy]] = {}

    def say(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.text_id = self.text_id % 0xFFFF + 1
        for msg in statustexts(text, severity, self.text_id):
            self.link.send(msg)
        if not self.opts.quiet:
            print(f"tpfc control: {text}", file=sys.stderr, flush=True)

    # --- the link -------------------------------------------------------------------------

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
            self.vehicle_seen = time.monotonic()
            if kind == "HEARTBEAT":
                armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if armed and not self.vehicle_armed:
                    self.inbox.clear()  # a new episode: what came before it is stale
                self.vehicle_armed = armed
            elif kind == "NAMED_VALUE_INT" and msg.name == "CFG_REV":
                self.cfg_rev = msg.value
            self.inbox.append(msg)

    def _answer(self, msg: mavlink.MAVLink_message) -> None:
        """A command addressed to the companion (a GCS's, routed by the vehicle): it takes none but
        a request for its heartbeat, and says so."""
        heartbeat = (
            msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE and msg.param1 == mavlink.MAVLINK_MSG_ID_HEARTBEAT
        )
        if heartbeat:
            self.next_heartbeat = 0.0
        result = mavlink.MAV_RESULT_ACCEPTED if heartbeat else mavlink.MAV_RESULT_UNSUPPORTED
        self.link.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def _send_plan_rev(self) -> None:
        self.link.mav.named_value_int_send(0, b"PLAN_REV", self.plan_rev)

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
                while self.inbox:
                    msg = self.inbox.popleft()
                    if match(msg):
                        return msg
                self.pump(retry - time.monotonic())
        raise LinkTimeoutError(f"the vehicle did not answer {what} within {timeout:g} s")

    # --- configuration and planning -------------------------------------------------------

    def read_params(self) -> dict[str, float]:
        """The whole parameter table: the list once, then each index still missing by READ."""
        params: dict[int, tuple[str, float]] = {}
        count: int | None = None
        heard = -np.inf
        deadline = time.monotonic() + 10.0

        def ask() -> None:
            if count is None:
                self.link.mav.param_request_list_send(*VEHICLE)
            elif time.monotonic() - heard >= 0.9 * RETRY_S:  # the list has stopped: fill its gaps
                missing = next(i for i in range(count) if i not in params)
                self.link.mav.param_request_read_send(*VEHICLE, b"", missing)

        while count is None or len(params) < count:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise LinkTimeoutError("the vehicle did not send its parameter table within 10 s")
            msg = self.await_message(lambda m: m.get_type() == "PARAM_VALUE", ask, "PARAM_VALUE", remaining)
            params[msg.param_index] = (msg.param_id, float(msg.param_value))
            count, heard = msg.param_count, time.monotonic()
        return dict(params.values())

    def read_goal(self) -> np.ndarray:
        o = self.await_message(
            lambda m: m.get_type() == "GPS_GLOBAL_ORIGIN",
            lambda: self.link.mav.command_long_send(
                *VEHICLE,
                mavlink.MAV_CMD_REQUEST_MESSAGE,
                0,
                mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
                0,
                0,
                0,
                0,
                0,
                0,
            ),
            "GPS_GLOBAL_ORIGIN",
        )
        origin = Origin.from_ints(o.latitude, o.longitude, o.altitude)
        count = self.await_message(
            lambda m: m.get_type() == "MISSION_COUNT",
            lambda: self.link.mav.mission_request_list_send(*VEHICLE, mavlink.MAV_MISSION_TYPE_MISSION),
            "MISSION_REQUEST_LIST",
        ).count
        if count == 0:
            return self.sc.problem.cost.goal.copy()
        last = count - 1
        item = self.await_message(
            lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq == last,
            lambda: self.link.mav.mission_request_int_send(*VEHICLE, last, mavlink.MAV_MISSION_TYPE_MISSION),
            "MISSION_REQUEST_INT",
        )
        self.link.mav.mission_ack_send(
            *VEHICLE, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION
        )
        return waypoint_goal(self.sc.problem.cost.goal, self.sc.problem.model.name, item, origin)

    def prepare(self) -> tuple[Scenario, Policy] | None:
        """Read the vehicle's configuration and plan for it; None if planning failed (said why)."""
        rev = self.cfg_rev
        params, goal = self.read_params(), self.read_goal()
        nu = self.sc.problem.model.nu
        needed = {"CTL_PERIOD", "TPFC_REPLAN_THR"} | {
            f"CTL_U{i}_{e}" for i in range(nu) for e in ("MIN", "MAX")
        }
        if not needed <= set(params):
            raise ValueError(
                f"the vehicle has no parameters {', '.join(sorted(needed - set(params)))}: "
                f"is it a `tpfc sim` of scenario {self.sc.name}?"
            )
        pb = self.sc.problem
        lo = np.array([_snap(params[f"CTL_U{i}_MIN"], pb.u_lower[i]) for i in range(nu)])
        hi = np.array([_snap(params[f"CTL_U{i}_MAX"], pb.u_upper[i]) for i in range(nu)])
        threshold = _snap(params["TPFC_REPLAN_THR"], self.sc.spec.replan.threshold)
        if abs(params["CTL_PERIOD"] - self.sc.problem.model.dt) > 1e-6:
            raise ValueError(
                f"the vehicle's CTL_PERIOD {params['CTL_PERIOD']:g} s differs from the scenario's "
                f"dt {self.sc.problem.model.dt:g} s: is it running another scenario?"
            )
        sc = with_overrides(self.sc, goal=goal, u_lower=lo, u_upper=hi, replan_threshold=threshold)
        ready = self.plan(sc)
        if ready is not None:
            self.plan_rev = rev
            self._send_plan_rev()
        return ready

    def plan(self, sc: Scenario) -> tuple[Scenario, Policy] | None:
        """The policy planned for this configuration (once per configuration); None if it failed."""
        pb = sc.problem
        key = (pb.cost.goal.tobytes(), pb.u_lower.tobytes(), pb.u_upper.tobytes(), sc.spec.replan.threshold)
        if key not in self.plans:
            try:
                policy = make_policy(sc, self.opts.method, scenario_guess(sc))
                policy.plan(pb.x0)
            except (PlanningError, GuessError) as err:
                self.say(f"planning failed: {err}", mavlink.MAV_SEVERITY_ERROR)
                if self.opts.arm:  # unattended (`tpfc run`): nobody will change the goal
                    raise
                return None
            self.plans[key] = (sc, policy)
            self.say(f"planned {self.opts.method}, cost {policy.nominal.cost:.6g}")
        return self.plans[key]

    # --- the episodes ---------------------------------------------------------------------

    def run(self) -> None:
        self.plan(self.sc)  # the scenario as it stands, while the vehicle starts up
        deadline = time.monotonic() + self.opts.wait_s
        while self.cfg_rev < 0:  # the vehicle's heartbeat carries its configuration revision
            if time.monotonic() > deadline:
                raise LinkTimeoutError(
                    f"no vehicle heartbeat on {self.link.address} within {self.opts.wait_s:g} s"
                )
            self.pump(0.5)
        ready, tried = None, None
        while self.opts.episodes is None or self.episodes_done < self.opts.episodes:
            if ready is None or self.plan_rev != self.cfg_rev:
                if tried == self.cfg_rev:  # planning failed for this configuration: wait for another
                    self.pump(0.5)
                    continue
                tried = self.cfg_rev
                ready = self.prepare()
                self.inbox.clear()
                continue
            if not self.vehicle_armed:
                self._await_arm()
                continue
            self.fly(*ready)

    def _await_arm(self) -> None:
        """Wait for the vehicle to be armed; with `--arm`, arm it: every time for a counted run
        (`--episodes K`), else once per configuration (further episodes are the GCS's call)."""
        again = self.opts.episodes is not None or self.armed_for != self.plan_rev
        if self.opts.arm and self.plan_rev == self.cfg_rev and again:
            self.next_heartbeat = 0.0  # the vehicle arms only with a companion it has heard
            self.pump(0.0)
            self.link.mav.command_long_send(
                *VEHICLE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
            )
        until = time.monotonic() + 1.0
        while not self.vehicle_armed and self.plan_rev == self.cfg_rev and time.monotonic() < until:
            self.pump(until - time.monotonic())
        if self.opts.episodes is not None and time.monotonic() - self.vehicle_seen > VEHICLE_SILENCE_S:
            raise LinkTimeoutError(f"the vehicle fell silent for {VEHICLE_SILENCE_S:g} s")

    def fly(self, sc: Scenario, policy: Policy) -> None:
        """Answer states with controls until the vehicle disarms."""
        pb = sc.problem
        sigma = np.maximum(np.abs(pb.u_lower), np.abs(pb.u_upper))
        policy.start(1)
        self.armed_for = self.plan_rev
        start, online, steps, replans = time.monotonic(), 0.0, 0, 0
        while self.vehicle_armed:
            if time.monotonic() - self.vehicle_seen > VEHICLE_SILENCE_S:
                raise LinkTimeoutError(f"the vehicle fell silent for {VEHICLE_SILENCE_S:g} s mid-episode")
            while self.inbox:
                msg = self.inbox.popleft()
                if msg.get_type() != "DEBUG_FLOAT_ARRAY" or msg.name != STATE_ARRAY or msg.array_id >= pb.N:
                    continue
                t0 = time.perf_counter()
                x = np.asarray(msg.data[: pb.model.nx], dtype=float)
                u = policy.act(msg.array_id, x[None])[0]
                controls = np.zeros(8)
                controls[: pb.model.nu] = u / sigma
                self.link.mav.set_actuator_control_target_send(msg.time_usec, 0, *VEHICLE, controls.tolist())
                online += time.perf_counter() - t0
                steps += 1
                n = int(np.asarray(policy.stats().get("replans", [0]))[0])
                if n > replans:
                    replans = n
                    self.say(f"replanned at step {msg.array_id} ({n} so far)")
                fraction = getattr(policy, "cost_fraction", None)
                if fraction is not None and msg.array_id > 0:
                    value = float(fraction(msg.array_id, x[None])[0])
                    self.link.mav.named_value_float_send(
                        msg.time_usec // 1000 & 0xFFFFFFFF, b"COST_FRAC", value
                    )
            self.pump(0.2)
        self._write(sc, policy, steps, online, time.monotonic() - start)
        self.episodes_done += 1

    def _write(self, sc: Scenario, policy: Policy, steps: int, online: float, wall: float) -> None:
        if self.opts.out is None:
            return
        stats = policy.stats()
        record = {
            "scenario": sc.name,
            "method": self.opts.method,
            "goal": sc.problem.cost.goal.tolist(),
            "nominal_cost": policy.nominal.cost,
            "nominal_x": policy.nominal.x.tolist(),
            "nominal_u": policy.nominal.u.tolist(),
            "steps": steps,
            "online_s": online,
            "wall_time_s": wall,
            "replans": int(np.asarray(stats.get("replans", [0]))[0]),
            "replan_failures": int(np.asarray(stats.get("replan_failures", [0]))[0]),
            "dropped": dict(self.link.dropped),
        }
        path = self.opts.out / f"companion-{self.episodes_done:03d}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(record))
        tmp.replace(path)
