"""`tpfc sim`: the PyBullet simulation as a MAVLink 2 vehicle (system 1, autopilot component).

One thread, one `select` loop over two links: the ground station's and the companion's. Messages
addressed to somebody else are routed to the other link unchanged; broadcasts are handled and
routed. Disarmed, the world stands still; arming resets it to the scenario's start and begins an
episode of N control periods. In lockstep the vehicle advances one period only when the control
stamped with the current state's `time_usec` arrives; in real time it advances on the wall clock
and holds each control for one period. Armed with no control for FS_TIMEOUT seconds → failsafe.
"""

from __future__ import annotations

import json
import select
import struct
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.experiments.physics_plant import SinglePhysics
from tpfc.app.mavlink.failsafe import HOVER_S, LANDED_Z_M, STOP_S, hover_land_control, stop_control
from tpfc.app.mavlink.frames import Origin, model_pose
from tpfc.app.mavlink.link import VEHICLE_ID, Link, statustexts
from tpfc.app.mavlink.mission import MISSION_MESSAGES, MissionServer
from tpfc.app.mavlink.params import ParamError, Params
from tpfc.app.mavlink.telemetry import TELEMETRY, Snapshot, state_array
from tpfc.app.scenarios import Scenario, with_overrides

SYSTEM, COMPONENT = VEHICLE_ID
COMPANION_SILENCE_S = 3.0  # no companion heartbeat this long → arming refused


@dataclass
class SimOptions:
    lockstep: bool = False
    speed: float | None = None  # lockstep no faster than this × real time (None: as fast as it goes)
    eps: float = 0.0
    friction: float = 0.9
    seed: int = 0
    timeout: float = 3.0
    origin: Origin = field(default_factory=Origin)
    episodes: int | None = None  # stop after this many; None: serve until interrupted
    out: Path = Path("out/sim")
    quiet: bool = False


def _whole(value: float, upper: int) -> int | None:
    """A command parameter that must be a whole number in [0, upper]; None if it is not."""
    if not np.isfinite(value) or value < 0 or value > upper or value != int(value):
        return None
    return int(value)


@dataclass
class Episode:
    """What one armed run recorded; written to `episode-NNN.json` when it ends."""

    number: int
    scenario: Scenario
    started: float
    x: list[np.ndarray]
    u: list[np.ndarray] = field(default_factory=list)
    latencies: list[float] = field(default_factory=list)
    collision_step: int | None = None
    failsafe_step: int | None = None
    end: str = "running"


class Vehicle:
    """The simulated vehicle behind its MAVLink links."""

    def __init__(self, sc: Scenario, gcs: Link | None, companion: Link, opts: SimOptions) -> None:
        self.sc, self.opts = sc, opts
        self.links = [link for link in (gcs, companion) if link is not None]
        self.gcs, self.companion = gcs, companion
        self.params = Params(sc, opts.eps, opts.friction, opts.seed, opts.timeout)
        self.origin = Origin.from_ints(*opts.origin.to_ints())  # exactly what GPS_GLOBAL_ORIGIN says
        pb = sc.problem
        self.model, self.nu, self.dt = pb.model.name, pb.model.nu, pb.model.dt
        self.dt_us = round(self.dt * 1e6)
        # goal or planning parameters changed → the companion must re-plan; counted from the boot
        # time, so a restarted vehicle never repeats a revision an old companion planned for
        self.cfg_rev = int(time.time()) % 2**30
        self.plan_rev = 0  # the revision the companion says it has planned for
        self.companion_seen = -np.inf
        self.armed, self.custom_mode = False, 0
        self.failsafe: str | None = None
        self.episode: Episode | None = None
        self.episodes_done = 0
        self.clock_us = 0  # simulation time, continuing across episodes
        self.intervals = {mid: (1.0 / hz if hz > 0 else 0.0) for mid, (_, hz) in TELEMETRY.items()}
        self.last_sent: dict[int, float] = {}
        self.mission = MissionServer(sc, self.origin, self.announce, self._reconfigured, lambda: self.armed)
        self.text_id = 0
        self.started = time.monotonic()
        self.next_heartbeat = 0.0
        self.plant = self._build_plant(sc)
        self.x = self.x_prev = self.plant.reset([0])[0]
        self.applied = np.zeros(self.nu)
        self.pending_us: int | None = None
        self.state_due: float | None = None  # lockstep with a speed limit: when to send the next state
        self.state_sent_at = 0.0
        self.last_control_at = 0.0
        self.latest_u = np.zeros(self.nu)
        self.next_step_at = 0.0
        self.failsafe_since, self.failsafe_kind = 0.0, "failsafe"

    # --- the loop -------------------------------------------------------------------------

    def run(self) -> None:
        opts = self.opts
        try:
            while opts.episodes is None or self.episodes_done < opts.episodes:
                now = time.monotonic()
                wait = max(0.0, min(self._deadline(now), now + 0.5) - now)
                ready, _, _ = select.select(self.links, [], [], wait)
                for link in ready:
                    for msg in link.receive():
                        self._route(link, msg)
                self._tick(time.monotonic())
        except KeyboardInterrupt:
            if self.episode is not None:
                self._end_episode("interrupted")
            raise
        finally:
            self.plant.plant.close()

    def _deadline(self, now: float) -> float:
        deadlines = [self.next_heartbeat]
        if not self.armed:
            deadlines.append(now + 0.05)  # disarmed telemetry on the wall clock
        elif self.failsafe or not self.opts.lockstep:
            deadlines.append(self.next_step_at)
        elif self.state_due is not None:
            deadlines.append(self.state_due)
        else:
            deadlines.append(self.state_sent_at + self.params["FS_TIMEOUT"])
        return min(deadlines)

    def _tick(self, now: float) -> None:
        if now >= self.next_heartbeat:
            self._heartbeat()
            self.next_heartbeat = now + 1.0
        if not self.armed:
            self._telemetry(now - self.started)
            return
        timeout = self.params["FS_TIMEOUT"]
        if self.failsafe:
            if now >= self.next_step_at:
                self._failsafe_step(now)
        elif self.opts.lockstep:
            if self.state_due is not None:
                if now >= self.state_due:
                    self._send_state()
            elif now - self.state_sent_at > timeout:
                self._enter_failsafe(now, f"no control for {timeout:g} s")
        elif now >= self.next_step_at:
            if now - self.last_control_at > timeout:
                self._enter_failsafe(now, f"no control for {timeout:g} s")
            else:
                self.next_step_at += self.dt
                fresh = now - self.last_control_at <= 1.5 * self.dt
                self._step(self.latest_u if fresh else self._hold(descend=False))

    # --- outgoing -------------------------------------------------------------------------

    def _broadcast(self, msg: mavlink.MAVLink_message) -> None:
        for link in self.links:
            link.send(msg)

    def announce(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT to both links (in MAVLink 2 chunks if long) and a line on stderr."""
        self.text_id = self.text_id % 0xFFFF + 1
        for msg in statustexts(text, severity, self.text_id):
            self._broadcast(msg)
        if not self.opts.quiet:
            print(f"tpfc sim: {text}", file=sys.stderr, flush=True)

    def _heartbeat(self) -> None:
        mav_type = mavlink.MAV_TYPE_QUADROTOR if self.model == "quadrotor" else mavlink.MAV_TYPE_GROUND_ROVER
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
        status = mavlink.MAV_STATE_STANDBY
        if self.armed:
            status = mavlink.MAV_STATE_CRITICAL if self.failsafe else mavlink.MAV_STATE_ACTIVE
        self._broadcast(
            mavlink.MAVLink_heartbeat_message(
                mav_type, mavlink.MAV_AUTOPILOT_GENERIC, base, self.custom_mode, status, 3
            )
        )
        self._broadcast(mavlink.MAVLink_named_value_int_message(self._boot_ms(), b"CFG_REV", self.cfg_rev))

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self.started) * 1000) & 0xFFFFFFFF

    def _snapshot(self) -> Snapshot:
        speeds = getattr(self.plant.plant.vehicle, "speeds", None)
        return Snapshot(
            time_usec=self.clock_us,
            step=len(self.episode.u) if self.episode else 0,
            x=self.x,
            pose=model_pose(self.model, self.x, self.x_prev, self.dt),
            applied=self.applied,
            rotor_speeds=None if speeds is None else np.asarray(speeds),
            origin=self.origin,
            sensors_ok=bool(np.all(np.isfinite(self.x))),
            refused=sum(
                lk.dropped[r] for lk in self.links for r in ("unsigned", "bad_signature", "replayed")
            ),
            malformed=sum(lk.dropped[r] for lk in self.links for r in ("malformed", "truncated")),
        )

    def _telemetry(self, clock: float) -> None:
        """Every stream whose interval has passed on `clock` (simulation time when armed)."""
        snap = None
        for mid, interval in self.intervals.items():
            if interval > 0 and clock - self.last_sent.get(mid, -np.inf) >= interval - 1e-9:
                snap = snap or self._snapshot()
                self._broadcast(TELEMETRY[mid][0](snap))
                self.last_sent[mid] = clock

    def _send_state(self) -> None:
        """The model state for the companion: in lockstep the vehicle now waits for its control."""
        self._broadcast(state_array(self._snapshot()))
        self.pending_us, self.state_sent_at, self.state_due = self.clock_us, time.monotonic(), None

    # --- incoming -------------------------------------------------------------------------

    def _route(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        if (msg.get_srcSystem(), msg.get_srcComponent()) == (SYSTEM, COMPONENT):
            link.dropped["spoofed"] += 1  # somebody else speaking as this vehicle
            return
        target = getattr(msg, "target_system", 0), getattr(msg, "target_component", 0)
        for_us = target[0] in (0, SYSTEM) and target[1] in (0, COMPONENT)
        if target != (SYSTEM, COMPONENT):
            for other in self.links:
                if other is not link:
                    other.write(msg.get_msgbuf())
        if for_us:
            kind = msg.get_type()
            handler = (
                self.mission.handle
                if kind in MISSION_MESSAGES
                else getattr(self, f"_on_{kind.lower()}", None)
            )
            if handler is None:
                return
            try:
                handler(link, msg)
            except (ValueError, TypeError, OverflowError, struct.error) as err:
                link.dropped["rejected"] += 1  # a well-formed message with values nobody can use
                print(f"tpfc sim: rejected {msg.get_type()}: {err}", file=sys.stderr, flush=True)

    def _on_heartbeat(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        if link is self.companion:
            self.companion_seen = time.monotonic()

    def _on_named_value_int(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        if link is self.companion and msg.name == "PLAN_REV":
            self.plan_rev = msg.value

    def _ack(self, link: Link, msg: mavlink.MAVLink_message, result: int) -> None:
        link.send(
            mavlink.MAVLink_command_ack_message(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )

    def _on_command_long(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        cmd, result = msg.command, mavlink.MAV_RESULT_ACCEPTED
        quad = self.model == "quadrotor"
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM or (quad and cmd == mavlink.MAV_CMD_NAV_TAKEOFF):
            arm = 1 if cmd == mavlink.MAV_CMD_NAV_TAKEOFF else _whole(msg.param1, 1)
            if arm is None:
                result = mavlink.MAV_RESULT_DENIED
            else:
                result = self._arm() if arm else self._disarm("disarmed by command")
        elif quad and cmd == mavlink.MAV_CMD_NAV_LAND:
            if not self.armed:
                result = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            elif not self.failsafe:  # already stopping or landing: nothing more to do
                self._enter_failsafe(time.monotonic(), "land commanded", announce_as="landing")
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            mode = _whole(msg.param2, 0xFFFFFFFF)
            if mode is None:
                result = mavlink.MAV_RESULT_DENIED
            else:
                self.custom_mode = mode
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, interval_us = _whole(msg.param1, 0xFFFFFF), msg.param2
            if not np.isfinite(interval_us):
                result = mavlink.MAV_RESULT_DENIED
            elif mid not in self.intervals:
                result = mavlink.MAV_RESULT_UNSUPPORTED
            elif interval_us == 0:
                hz = TELEMETRY[mid][1]
                self.intervals[mid] = 1.0 / hz if hz > 0 else 0.0
            else:
                self.intervals[mid] = 0.0 if interval_us < 0 else interval_us * 1e-6
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            result = self._request_message(link, _whole(msg.param1, 0xFFFFFF))
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self._ack(link, msg, result)

    def _on_file_transfer_protocol(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        """No MAVLink FTP here: a NAK (UnknownCommand) at once, so a GCS that tries FTP first for
        the parameters (MAVProxy) falls back to PARAM_REQUEST_LIST without waiting out timeouts."""
        req = bytes(msg.payload)
        seq = (int.from_bytes(req[0:2], "little") + 1) & 0xFFFF
        reply = bytearray(251)
        reply[0:2], reply[2], reply[3], reply[4], reply[5] = seq.to_bytes(2, "little"), req[2], 129, 1, req[3]
        reply[12] = 7  # MAV_FTP_ERR_UNKNOWNCOMMAND
        link.send(
            mavlink.MAVLink_file_transfer_protocol_message(
                0, msg.get_srcSystem(), msg.get_srcComponent(), list(reply)
            )
        )

    def _on_command_int(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        self._ack(link, msg, mavlink.MAV_RESULT_UNSUPPORTED)  # this vehicle takes COMMAND_LONG

    def _request_message(self, link: Link, mid: int | None) -> int:
        if mid in TELEMETRY:
            link.send(TELEMETRY[mid][0](self._snapshot()))
        elif mid == mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY:
            link.send(state_array(self._snapshot()))
        elif mid == mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            link.send(mavlink.MAVLink_gps_global_origin_message(*self.origin.to_ints(), self.clock_us))
        elif mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            self._heartbeat()
        else:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED

    # parameters

    def _param_value(self, i: int) -> mavlink.MAVLink_message:
        p = self.params.table[i]
        return mavlink.MAVLink_param_value_message(
            p.name.encode(), p.value, mavlink.MAV_PARAM_TYPE_REAL32, len(self.params), i
        )

    def _on_param_request_list(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        for i in range(len(self.params)):
            link.send(self._param_value(i))

    def _on_param_request_read(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        i = msg.param_index if msg.param_index >= 0 else self.params.index.get(msg.param_id, -1)
        if 0 <= i < len(self.params):
            link.send(self._param_value(i))

    def _on_param_set(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        try:
            before = self.params.get(msg.param_id)
            p = self.params.set(msg.param_id, msg.param_value, self.armed)
            changed = p.value != before
        except ParamError as err:
            self.announce(f"param refused: {err}", mavlink.MAV_SEVERITY_WARNING)
            if msg.param_id in self.params.index:  # the unchanged value tells the GCS it failed
                link.send(self._param_value(self.params.index[msg.param_id]))
            return
        if p.planning and changed:
            self._reconfigured()
        self._broadcast(self._param_value(self.params.index[p.name]))

    # controls

    def _sigma(self) -> np.ndarray:
        lo, hi = self.params.bounds()
        return np.maximum(np.abs(lo), np.abs(hi))

    def _on_set_actuator_control_target(self, link: Link, msg: mavlink.MAVLink_message) -> None:
        if link is not self.companion:
            link.dropped["control_not_from_companion"] += 1
            return
        c = np.asarray(msg.controls[: self.nu], dtype=float)
        if not np.all(np.isfinite(c)):
            link.dropped["bad_control"] += 1
            return
        if not self.armed or self.failsafe:
            return
        u = np.clip(c, -1.0, 1.0) * self._sigma()
        now = time.monotonic()
        if msg.time_usec == self.pending_us:
            self.episode.latencies.append(now - self.state_sent_at)
        if self.opts.lockstep:
            if msg.time_usec != self.pending_us:
                link.dropped["stale_control"] += 1
                return
            self.pending_us = None
            self._step(u)
        elif self.pending_us is not None and msg.time_usec in (self.pending_us, self.pending_us - self.dt_us):
            self.latest_u, self.last_control_at = u, now  # for the newest state or the one before
        else:
            link.dropped["stale_control"] += 1

    # --- episodes -------------------------------------------------------------------------

    def _build_plant(self, sc: Scenario) -> SinglePhysics:
        return SinglePhysics(
            sc, self.params["TPFC_EPS"], int(self.params["SIM_SEED"]), self.params["SIM_FRICTION"]
        )

    def _reconfigured(self) -> None:
        """The goal or a planning parameter changed: the companion must plan again before arming."""
        self.cfg_rev += 1

    def _prearm_problem(self) -> str | None:
        silent = time.monotonic() - self.companion_seen
        if silent > COMPANION_SILENCE_S:
            return "no companion yet" if np.isinf(silent) else f"companion silent {silent:.0f} s (planning?)"
        if self.plan_rev != self.cfg_rev:
            return "companion has not planned for this goal"
        return None

    def _arm(self) -> int:
        if self.armed:
            return mavlink.MAV_RESULT_ACCEPTED
        problem = self._prearm_problem()
        if problem is not None:
            self.announce(f"arming refused: {problem}", mavlink.MAV_SEVERITY_WARNING)
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        lo, hi = self.params.bounds()
        sc = with_overrides(self.sc, goal=self.mission.goal, u_lower=lo, u_upper=hi)
        self.plant.plant.close()
        self.plant = self._build_plant(sc)
        self.x = self.x_prev = self.plant.reset([self.episodes_done])[0]
        self.applied = np.zeros(self.nu)
        self.episode = Episode(self.episodes_done, sc, time.monotonic(), [self.x.copy()])
        self.armed, self.failsafe = True, None
        self.last_sent.clear()
        now = time.monotonic()
        self.last_control_at, self.next_step_at = now, now + self.dt
        self.latest_u = np.zeros(self.nu)
        self._heartbeat()
        self.announce("armed")
        self._telemetry(self.clock_us * 1e-6)
        self._send_state()
        return mavlink.MAV_RESULT_ACCEPTED

    def _disarm(self, why: str) -> int:
        if self.armed:
            self.announce(why)
            self._end_episode(why)
        return mavlink.MAV_RESULT_ACCEPTED

    def _step(self, u: np.ndarray) -> None:
        """Advance one control period with u, record it, report events, send the next state."""
        ep = self.episode
        self.x_prev = self.x
        self.x = self.plant.step(u[None])[0]
        self.applied = self.plant.applied[0]
        self.clock_us += self.dt_us
        ep.x.append(self.x.copy())
        ep.u.append(self.applied.copy())
        k = len(ep.u)
        if ep.collision_step is None and self.plant.plant.collided:
            ep.collision_step = k
            self.announce(f"collision at step {k}", mavlink.MAV_SEVERITY_CRITICAL)
        self._telemetry(self.clock_us * 1e-6)
        if not np.all(np.isfinite(self.x)):
            self.announce("state not finite: episode aborted", mavlink.MAV_SEVERITY_CRITICAL)
            return self._end_episode("diverged")
        if self.failsafe:
            return
        if k >= ep.scenario.problem.N:
            dist = float(ep.scenario.problem.goal_distance(self.x))
            if dist < ep.scenario.problem.goal_tolerance:
                self.announce(f"goal reached, {dist:.3f} m off")
            else:
                self.announce(f"episode over {dist:.2f} m from goal", mavlink.MAV_SEVERITY_WARNING)
            return self._end_episode("completed")
        if self.opts.lockstep and self.opts.speed is not None:  # at most `speed` × real time
            self.state_due = ep.started + k * self.dt / self.opts.speed
            return  # the loop sends it when due
        self._send_state()

    def _enter_failsafe(self, now: float, why: str, announce_as: str = "failsafe") -> None:
        """Stop (ground) or hover then land (quadrotor): for a silent companion, or on command."""
        quad = self.model == "quadrotor"
        self.failsafe_kind = announce_as
        self.failsafe = "hover" if quad else "stop"
        self.failsafe_since, self.next_step_at = now, now
        self.episode.failsafe_step = len(self.episode.u)
        action = "hover, then land" if quad else "stop"
        self.announce(f"{announce_as}: {why}: {action}", mavlink.MAV_SEVERITY_CRITICAL)
        self._heartbeat()

    def _hold(self, descend: bool) -> np.ndarray:
        """What the vehicle does on its own: stop, or hover (descend: land)."""
        if self.model == "quadrotor":
            u = hover_land_control(self.x, self.episode.scenario.problem.model.params, descend)
        else:
            u = stop_control(self.nu)
        return np.clip(u, *self.params.bounds())

    def _failsafe_step(self, now: float) -> None:
        """One period of the failsafe on the wall clock, until stopped or landed, then disarm."""
        self.next_step_at = max(self.next_step_at + self.dt, now)
        elapsed = now - self.failsafe_since
        if self.failsafe == "hover" and elapsed >= HOVER_S:
            self.failsafe = "land"
        self._step(self._hold(descend=self.failsafe == "land"))
        if not self.armed:
            return  # the step ended the episode (diverged)
        landed = self.model == "quadrotor" and self.failsafe == "land" and self.x[2] < LANDED_Z_M
        if landed or (self.model != "quadrotor" and elapsed >= STOP_S):
            kind = self.failsafe_kind
            self.announce(f"{kind}: landed, disarmed" if landed else f"{kind}: stopped, disarmed")
            self._end_episode("failsafe" if kind == "failsafe" else "landed on command")

    def _end_episode(self, why: str) -> None:
        ep = self.episode
        ep.end = why
        self.armed, self.failsafe, self.pending_us, self.state_due = False, None, None, None
        self.episode, self.episodes_done = None, self.episodes_done + 1
        self.last_sent.clear()  # disarmed telemetry runs on the wall clock again
        self._heartbeat()
        self._write(ep)

    def _write(self, ep: Episode) -> None:
        """The episode's record, written atomically (an interrupted run keeps what it had)."""
        pb = ep.scenario.problem
        x, u = np.array(ep.x), np.array(ep.u).reshape(-1, self.nu)
        lat = np.array(ep.latencies)
        record = {
            "scenario": self.sc.name,
            "episode": ep.number,
            "end": ep.end,
            "lockstep": self.opts.lockstep,
            "eps": self.params["TPFC_EPS"],
            "seed": int(self.params["SIM_SEED"]),
            "friction": self.params["SIM_FRICTION"],
            "goal": pb.cost.goal.tolist(),
            "u_lower": pb.u_lower.tolist(),
            "u_upper": pb.u_upper.tolist(),
            "steps": len(u),
            "collision_step": ep.collision_step,
            "failsafe_step": ep.failsafe_step,
            "goal_distance_m": float(pb.goal_distance(x[-1])) if np.all(np.isfinite(x[-1])) else None,
            "wall_time_s": time.monotonic() - ep.started,
            "latency_median_s": float(np.median(lat)) if lat.size else None,
            "latency_p99_s": float(np.percentile(lat, 99)) if lat.size else None,
            "dropped": {name: dict(link.dropped) for name, link in self._named_links()},
            "received": {name: link.received for name, link in self._named_links()},
            "x": x.tolist(),
            "u": u.tolist(),
            "latencies_s": lat.tolist(),
        }
        out = self.opts.out / f"episode-{ep.number:03d}.json"
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(".tmp")
        tmp.write_text(json.dumps(record))
        tmp.replace(out)

    def _named_links(self) -> list[tuple[str, Link]]:
        return [(n, lk) for n, lk in (("gcs", self.gcs), ("companion", self.companion)) if lk is not None]
