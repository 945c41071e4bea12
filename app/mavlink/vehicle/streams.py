"""The telemetry scheduler: which streams are due, at intervals a GCS may change.

Streams run on the clock the vehicle gives: simulation time while armed (so a lockstep episode
sends the same telemetry however fast it runs), the wall clock while disarmed. A snapshot of the
vehicle is taken only when some stream is due.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.mavlink.telemetry import TELEMETRY, Builder, Snapshot, gps_global_origin, state_array
from tpfc.app.mavlink.vehicle.arming import FAILSAFE_STATES, ArmState
from tpfc.app.mavlink.vehicle.autopilot import HOLD, LAND, ON_REQUEST, STATUS

Streams = Mapping[int, tuple[Builder, float]]  # message id → (builder, default rate in Hz; 0: off)
VEHICLE_STREAMS: Streams = {**TELEMETRY, **STATUS}  # what `tpfc sim` sends a ground station
# what REQUEST_MESSAGE may ask for besides the streams and the HEARTBEAT (which goes to both links)
ONLY_ON_REQUEST: dict[int, Builder] = {
    mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: state_array,
    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: gps_global_origin,
    **ON_REQUEST,
}


def _interval(hz: float) -> float:
    """A stream's interval in seconds for a rate in Hz (0: off)."""
    return 1.0 / hz if hz > 0 else 0.0


_FAILSAFE_MODES = {ArmState.FAILSAFE_STOP: HOLD, ArmState.FAILSAFE_HOVER: HOLD, ArmState.FAILSAFE_LAND: LAND}


def heartbeat(mav_type: int, state: ArmState, custom_mode: int) -> mavlink.MAVLink_message:
    """HEARTBEAT as PX4 shows it: guided with a custom mode, SAFETY_ARMED when armed, and
    system_status STANDBY (disarmed), ACTIVE (armed) or CRITICAL (failsafe). In a failsafe the
    mode shown is what the vehicle does by itself (HOLD, LAND), as PX4 switches modes."""
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    status = mavlink.MAV_STATE_STANDBY
    if state is not ArmState.DISARMED:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_CRITICAL if state in FAILSAFE_STATES else mavlink.MAV_STATE_ACTIVE
    mode = _FAILSAFE_MODES.get(state, custom_mode)
    return mavlink.MAVLink_heartbeat_message(mav_type, mavlink.MAV_AUTOPILOT_GENERIC, base, mode, status, 3)


class TelemetryScheduler:
    """Stream intervals and last-sent times of `streams`; `snapshot` is the vehicle as it is now."""

    def __init__(self, snapshot: Callable[[], Snapshot], streams: Streams = TELEMETRY) -> None:
        self.snapshot, self.streams = snapshot, streams
        self.intervals = {mid: _interval(hz) for mid, (_, hz) in streams.items()}
        self.last_sent: dict[int, float] = {}

    def restart(self) -> None:
        """The clock changes (arming: simulation time; disarming: the wall clock): all due now."""
        self.last_sent.clear()

    def due(self, clock: float) -> list[mavlink.MAVLink_message]:
        """The messages of every stream whose interval has passed on `clock`."""
        out: list[mavlink.MAVLink_message] = []
        snap: Snapshot | None = None
        for mid, interval in self.intervals.items():
            if interval > 0 and clock - self.last_sent.get(mid, -np.inf) >= interval - 1e-9:
                snap = snap or self.snapshot()
                out.append(self.streams[mid][0](snap))
                self.last_sent[mid] = clock
        return out

    def set_interval(self, mid: int | None, interval_us: float) -> int:
        """SET_MESSAGE_INTERVAL: µs; −1 (any negative) off, 0 the default. A MAV_RESULT."""
        if not np.isfinite(interval_us):
            return mavlink.MAV_RESULT_DENIED
        if mid is None or mid not in self.intervals:
            return mavlink.MAV_RESULT_UNSUPPORTED
        if interval_us == 0:
            self.intervals[mid] = _interval(self.streams[mid][1])
        else:
            self.intervals[mid] = 0.0 if interval_us < 0 else interval_us * 1e-6
        return mavlink.MAV_RESULT_ACCEPTED

    def request(self, mid: int | None) -> mavlink.MAVLink_message | None:
        """REQUEST_MESSAGE: the message now, or None if it is not one this vehicle sends."""
        if mid is None:
            return None
        builder = self.streams[mid][0] if mid in self.streams else ONLY_ON_REQUEST.get(mid)
        return None if builder is None else builder(self.snapshot())
