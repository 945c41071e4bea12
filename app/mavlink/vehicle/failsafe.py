"""What the vehicle does by itself when the companion falls silent while armed.

Ground vehicles stop: zero speed and steering rate. The quadrotor hovers for a moment, then
descends at a fixed rate until it is near the ground: a small-angle attitude controller that
levels the body and damps horizontal motion, with thrust holding the vertical speed.
"""

from __future__ import annotations

import numpy as np

HOVER_S = 1.0
DESCENT_MPS = 0.5
LANDED_Z_M = 0.15
STOP_S = 1.0


def stop_control(nu: int) -> np.ndarray:
    return np.zeros(nu)


def hold_control(
    airborne: bool,
    x: np.ndarray,
    params: dict[str, float],
    descend: bool,
    bounds: tuple[np.ndarray, np.ndarray],
) -> np.ndarray:
    """One period of the vehicle flying itself, within the control bounds: stop, or hover
    (descending if `descend`)."""
    u = hover_land_control(x, params, descend) if airborne else stop_control(len(bounds[0]))
    return np.clip(u, *bounds)


def hover_land_control(x: np.ndarray, params: dict[str, float], descend: bool) -> np.ndarray:
    """(thrust, τx, τy, τz) holding level attitude and the vertical speed (0, or −DESCENT_MPS)."""
    m, g = params["mass"], params["g"]
    roll, pitch, yaw = x[3:6]
    v, w = x[6:9], x[9:12]
    vz_ref = -DESCENT_MPS if descend else 0.0
    thrust = m * (g + 2.0 * (vz_ref - v[2])) / max(np.cos(roll) * np.cos(pitch), 0.5)
    # damp horizontal velocity by tilting against it (FLU body, ZYX Euler: pitch → +x, roll → −y)
    ax, ay = -1.0 * v[0], -1.0 * v[1]
    c, s = np.cos(yaw), np.sin(yaw)
    pitch_ref = np.clip((c * ax + s * ay) / g, -0.2, 0.2)
    roll_ref = np.clip((s * ax - c * ay) / g, -0.2, 0.2)
    inertia = np.array([params["Ixx"], params["Iyy"], params["Izz"]])
    err = np.array([roll_ref - roll, pitch_ref - pitch, 0.0])
    torque = inertia * (36.0 * err - 12.0 * w)
    return np.r_[thrust, torque]
