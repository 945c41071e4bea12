"""Frame conversions between the models (ENU world, FLU body) and MAVLink (NED world, FRD body).

The models and PyBullet use x east, y north, z up and a body frame x forward, y left, z up;
MAVLink's local frame is x north, y east, z down with a body frame x forward, y right, z down.
Both changes of basis are their own inverse. Geodetic positions use a local tangent plane at a
configurable origin (adequate over the few hundred metres a scenario spans).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from tpfc.app.domain.vehicles import vehicle_kind

ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])
EARTH_RADIUS_M = 6378137.0


@dataclass(frozen=True)
class Origin:
    """Geodetic position of the local frame's origin (default: PX4 SITL's Zurich field)."""

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    alt_m: float = 488.0

    def to_ints(self) -> tuple[int, int, int]:
        """As GPS_GLOBAL_ORIGIN carries it: 1e-7 degrees and millimetres."""
        return round(self.lat_deg * 1e7), round(self.lon_deg * 1e7), round(self.alt_m * 1000)

    @staticmethod
    def from_ints(lat_e7: int, lon_e7: int, alt_mm: int) -> Origin:
        """The origin a GPS_GLOBAL_ORIGIN describes; the vehicle uses it too, so both ends of a
        link convert waypoints with the very same numbers."""
        return Origin(lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3)

    def to_geodetic(self, enu: np.ndarray) -> tuple[float, float, float]:
        lat = self.lat_deg + np.degrees(enu[1] / EARTH_RADIUS_M)
        lon = self.lon_deg + np.degrees(enu[0] / (EARTH_RADIUS_M * np.cos(np.radians(self.lat_deg))))
        return float(lat), float(lon), float(self.alt_m + enu[2])

    def to_enu(self, lat_deg: float, lon_deg: float, rel_alt_m: float) -> np.ndarray:
        north = np.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        east = np.radians(lon_deg - self.lon_deg) * EARTH_RADIUS_M * np.cos(np.radians(self.lat_deg))
        return np.array([east, north, rel_alt_m])


def parse_origin(text: str) -> Origin:
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--origin {text!r}: expected LAT,LON,ALT in degrees and metres") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise ValueError(f"--origin {text!r}: latitude or longitude out of range")
    return Origin(lat, lon, alt)


def yaw_enu_to_ned(yaw: float) -> float:
    """Heading from east counter-clockwise → heading from north clockwise (also the inverse),
    wrapped to (−π, π]."""
    return wrap_angle(np.pi / 2 - yaw)


def wrap_angle(a: float) -> float:
    return float(np.pi - (np.pi - a) % (2 * np.pi))


@dataclass(frozen=True)
class Pose:
    """A vehicle's pose and twist in MAVLink frames: NED position/velocity, FRD attitude and rates."""

    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray  # (w, x, y, z), body FRD → world NED
    euler: np.ndarray  # roll, pitch, yaw (ZYX), NED/FRD
    rates: np.ndarray  # body FRD

    def standing(self) -> Pose:
        """The same pose at rest: a world that does not step does not move."""
        return replace(self, velocity=np.zeros(3), rates=np.zeros(3))


def pose_from_enu(
    position: np.ndarray, euler_enu: np.ndarray, velocity: np.ndarray, rates_flu: np.ndarray
) -> Pose:
    """Convert an ENU/FLU pose (roll, pitch, yaw as PyBullet's extrinsic xyz) to NED/FRD."""
    R_enu = Rotation.from_euler("xyz", euler_enu).as_matrix()
    R_ned = Rotation.from_matrix(ENU_TO_NED @ R_enu @ FLU_TO_FRD)
    x, y, z, w = R_ned.as_quat()
    return Pose(
        position=ENU_TO_NED @ position,
        velocity=ENU_TO_NED @ velocity,
        quaternion=np.array([w, x, y, z]),
        euler=R_ned.as_euler("xyz"),
        rates=FLU_TO_FRD @ rates_flu,
    )


def model_pose(model: str, x: np.ndarray, x_prev: np.ndarray, dt: float) -> Pose:
    """The MAVLink pose of a model state; ground vehicles' twist by differences of two states."""
    if vehicle_kind(model).rigid_body:
        return pose_from_enu(x[0:3], x[3:6], x[6:9], x[9:12])
    position = np.array([x[0], x[1], 0.0])
    velocity = np.array([x[0] - x_prev[0], x[1] - x_prev[1], 0.0]) / dt
    yaw_rate = (x[2] - x_prev[2]) / dt
    return pose_from_enu(position, np.array([0.0, 0.0, x[2]]), velocity, np.array([0.0, 0.0, yaw_rate]))
