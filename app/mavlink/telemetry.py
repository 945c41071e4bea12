"""The vehicle's telemetry: one snapshot of the simulation → the MAVLink messages a GCS expects.

The model-specific state is the whole model state vector (model coordinates: ENU metres, radians,
FLU body rates) in DEBUG_FLOAT_ARRAY named `tpfc_x`, with `array_id` the step index and
`time_usec` the simulation time of that step; the companion controls from it, and in lockstep it
answers with a control carrying the same `time_usec`. Applied controls (and, for the quadrotor,
rotor speeds in rad/s after them) go in ACTUATOR_OUTPUT_STATUS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from tpfc.app.domain.vehicles import VehicleKind
from tpfc.app.mavlink.frames import Origin, Pose, yaw_enu_to_ned

STATE_ARRAY = "tpfc_x"
MAX_GOAL_M = 10_000.0  # a goal further from the origin is a mistake, not a mission
GOAL_SNAP_M = 0.02


@dataclass(frozen=True)
class Snapshot:
    time_usec: int
    step: int
    x: np.ndarray  # model state
    pose: Pose
    applied: np.ndarray  # controls applied over the last period
    rotor_speeds: np.ndarray | None
    origin: Origin
    sensors_ok: bool
    refused: int = 0  # messages dropped for their signature (unsigned, forged, replayed)
    malformed: int = 0  # malformed or truncated datagrams
    armable: bool = False  # an arm command would be accepted now (SYS_STATUS's PREARM_CHECK)
    home: Pose | None = None  # where the episode starts (HOME_POSITION)
    in_air: bool = False
    throttle: float = 0.0  # the first control's share of its bound
    uid: bytes = bytes(18)

    @property
    def boot_ms(self) -> int:
        return (self.time_usec // 1000) & 0xFFFFFFFF


def _f32(values: np.ndarray, size: int) -> list[float]:
    out = np.zeros(size, dtype=np.float32)
    out[: len(values)] = values
    return out.tolist()


SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
)


def sys_status(s: Snapshot) -> mavlink.MAVLink_message:
    """The simulated sensors (gyro, accelerometer, magnetometer, GPS: what MAVSDK's health checks
    read) are present and healthy while the state is finite; PREARM_CHECK is healthy exactly when
    arming would be accepted (MAVSDK's `is_armable`), as PX4 sets it. Link health rides in the
    error counters: errors_count1 signature refusals, errors_count2 malformed datagrams,
    errors_comm both (each saturating at 65535)."""
    sensors = SENSORS
    health = sensors if s.sensors_ok else 0
    health |= mavlink.MAV_SYS_STATUS_GEOFENCE  # no fence, so never in breach (MAVProxy reads this bit)
    if s.armable:
        health |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
    refused, malformed = min(s.refused, 0xFFFF), min(s.malformed, 0xFFFF)
    total = min(s.refused + s.malformed, 0xFFFF)
    return mavlink.MAVLink_sys_status_message(
        sensors, sensors, health, 0, 12600, -1, -1, 0, total, refused, malformed, 0, 0
    )


def attitude(s: Snapshot) -> mavlink.MAVLink_message:
    r, p, y = s.pose.euler
    wr, wp, wy = s.pose.rates
    return mavlink.MAVLink_attitude_message(s.boot_ms, r, p, y, wr, wp, wy)


def local_position_ned(s: Snapshot) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_local_position_ned_message(s.boot_ms, *s.pose.position, *s.pose.velocity)


def odometry(s: Snapshot) -> mavlink.MAVLink_message:
    nan21 = [float("nan")] * 21
    return mavlink.MAVLink_odometry_message(
        s.time_usec,
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_BODY_FRD,
        *s.pose.position,
        s.pose.quaternion.tolist(),
        *_world_to_body(s.pose),  # ODOMETRY's twist is in the child (body) frame
        *s.pose.rates,
        nan21,
        nan21,
        0,
        mavlink.MAV_ESTIMATOR_TYPE_NAIVE,
        100,
    )


def _world_to_body(pose: Pose) -> np.ndarray:
    """The world-frame velocity in the body frame."""
    w, x, y, z = pose.quaternion
    return Rotation.from_quat([x, y, z, w]).inv().apply(pose.velocity)


def global_position_int(s: Snapshot) -> mavlink.MAVLink_message:
    enu = np.array([s.pose.position[1], s.pose.position[0], -s.pose.position[2]])
    lat, lon, alt = s.origin.to_geodetic(enu)
    heading = np.degrees(s.pose.euler[2]) % 360.0
    vn, ve, vd = (round(v * 100) for v in s.pose.velocity)
    return mavlink.MAVLink_global_position_int_message(
        s.boot_ms, round(lat * 1e7), round(lon * 1e7), round(alt * 1000), round(enu[2] * 1000), vn, ve, vd,
        round(heading * 100) % 36000,
    )  # fmt: skip


def state_array(s: Snapshot) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_debug_float_array_message(s.time_usec, STATE_ARRAY.encode(), s.step, _f32(s.x, 58))


def actuator_output_status(s: Snapshot) -> mavlink.MAVLink_message:
    values = s.applied if s.rotor_speeds is None else np.r_[s.applied, s.rotor_speeds]
    return mavlink.MAVLink_actuator_output_status_message(
        s.time_usec, (1 << len(values)) - 1, _f32(values, 32)
    )


def gps_global_origin(s: Snapshot) -> mavlink.MAVLink_message:
    """Where the local frame sits on the globe: the companion places the goal's waypoint by it."""
    return mavlink.MAVLink_gps_global_origin_message(*s.origin.to_ints(), s.time_usec)


Builder = Callable[[Snapshot], mavlink.MAVLink_message]

# message id → (builder, default rate in Hz of simulation time; 0: only on request)
TELEMETRY: dict[int, tuple[Builder, float]] = {
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: (sys_status, 1.0),
    mavlink.MAVLINK_MSG_ID_ATTITUDE: (attitude, 10.0),
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: (local_position_ned, 10.0),
    mavlink.MAVLINK_MSG_ID_ODOMETRY: (odometry, 10.0),
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: (global_position_int, 5.0),
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: (actuator_output_status, 10.0),
}


def goal_item(goal_enu: np.ndarray, yaw_enu: float | None, origin: Origin) -> mavlink.MAVLink_message:
    """The goal as the mission's single waypoint, in the global frame a map-based GCS shows."""
    lat, lon, _ = origin.to_geodetic(goal_enu)
    yaw = float("nan") if yaw_enu is None else float(np.degrees(yaw_enu_to_ned(yaw_enu)) % 360.0)
    frame, mission = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_MISSION_TYPE_MISSION
    return mavlink.MAVLink_mission_item_int_message(
        0, 0, 0, frame, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1,
        0, 0, 0, yaw, round(lat * 1e7), round(lon * 1e7), float(goal_enu[2]), mission,
    )  # fmt: skip


def item_to_enu(item: mavlink.MAVLink_message, origin: Origin) -> tuple[np.ndarray, float | None]:
    """A MISSION_ITEM_INT waypoint → (ENU position, ENU yaw or None); ValueError if unusable."""
    if item.command != mavlink.MAV_CMD_NAV_WAYPOINT:
        raise ValueError(f"mission item {item.seq}: command {item.command} is not NAV_WAYPOINT (16)")
    global_frames = (
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL,
    )
    if item.frame in global_frames:
        z = (
            item.z - origin.alt_m
            if item.frame in (mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL)
            else item.z
        )
        enu = origin.to_enu(item.x * 1e-7, item.y * 1e-7, z)
    elif item.frame == mavlink.MAV_FRAME_LOCAL_NED:
        enu = np.array([item.y * 1e-4, item.x * 1e-4, -item.z])
    elif item.frame == mavlink.MAV_FRAME_LOCAL_ENU:
        enu = np.array([item.x * 1e-4, item.y * 1e-4, item.z])
    else:
        raise ValueError(f"mission item {item.seq}: frame {item.frame} is not a global or local frame")
    if not np.all(np.isfinite(enu)) or np.any(np.abs(enu) > MAX_GOAL_M):
        raise ValueError(f"mission item {item.seq}: position not finite or beyond {MAX_GOAL_M:g} m")
    yaw = None if not np.isfinite(item.param4) else yaw_enu_to_ned(np.radians(item.param4))
    return enu, yaw


def waypoint_goal(
    goal: np.ndarray, kind: VehicleKind, item: mavlink.MAVLink_message, origin: Origin
) -> np.ndarray:
    """The model goal a waypoint asks for: its position (and heading if given), the rest of `goal`
    unchanged (velocities, steering and trailer angles come from the scenario); within
    GOAL_SNAP_M of the scenario's goal, exactly that goal."""
    enu, yaw = item_to_enu(item, origin)
    out = np.array(goal, dtype=float)
    d = kind.position_dims
    out[:d] = enu[:d]
    if yaw is not None:
        out[kind.yaw_index] = yaw
    # a waypoint carries 1e-7° (≈ 1 cm) and a float32 heading: that close, the scenario's own goal
    tolerance = np.full(len(out), 1e-6)
    tolerance[:d] = GOAL_SNAP_M
    return np.array(goal, dtype=float) if np.all(np.abs(out - goal) <= tolerance) else out
