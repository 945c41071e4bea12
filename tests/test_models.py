"""The three models against their equations, written out independently in numpy."""

from __future__ import annotations

import numpy as np
import pytest

from tpfc.app.domain.vehicles import VehicleKind
from tpfc.controllers.models import QUADROTOR_DEFAULTS, car, quadrotor, trailers

RNG = np.random.default_rng(11)


def euler_step(model, x, u):
    return np.asarray(model.F()(x, u)).ravel()


def test_car_follows_its_kinematics() -> None:
    m, L, dt = car(0.1, L=0.335), 0.335, 0.1
    for _ in range(5):
        x, u = RNG.uniform(-1, 1, 4), RNG.uniform(-1, 1, 2)
        rate = [u[0] * np.cos(x[2]), u[0] * np.sin(x[2]), u[0] * np.tan(x[3]) / L, u[1]]
        np.testing.assert_allclose(euler_step(m, x, u), x + dt * np.array(rate), rtol=1e-12)


def test_trailers_follow_their_kinematics_and_hitch_points() -> None:
    m, L, d1, d2, dt = trailers(0.1, 0.5, 1.0, 1.5), 0.5, 1.0, 1.5, 0.1
    x, u = RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 2)
    th, ph, t1, t2 = x[2:]
    rate = [
        u[0] * np.cos(th),
        u[0] * np.sin(th),
        u[0] * np.tan(ph) / L,
        u[1],
        u[0] / d1 * np.sin(th - t1),
        u[0] / d2 * np.cos(th - t1) * np.sin(t1 - t2),
    ]
    np.testing.assert_allclose(euler_step(m, x, u), x + dt * np.array(rate), rtol=1e-12)
    p1 = np.asarray(m.points["trailer1"](x)).ravel()
    p2 = np.asarray(m.points["trailer2"](x)).ravel()
    np.testing.assert_allclose(np.linalg.norm(p1 - x[:2]), d1)
    np.testing.assert_allclose(np.linalg.norm(p2 - p1), d2)


def test_quadrotor_hovers_at_weight_and_accelerates_along_its_tilted_thrust() -> None:
    m = quadrotor(0.1)
    mass, g = QUADROTOR_DEFAULTS["mass"], QUADROTOR_DEFAULTS["g"]
    x = np.zeros(12)
    x[2] = 1.0
    np.testing.assert_allclose(euler_step(m, x, [mass * g, 0, 0, 0]), x, atol=1e-12)
    x[3] = 0.2  # roll right: thrust tips toward −y
    xn = euler_step(m, x, [mass * g, 0, 0, 0])
    np.testing.assert_allclose(xn[6:9] / 0.1, [0.0, -g * np.sin(0.2), g * (np.cos(0.2) - 1)], atol=1e-12)


def test_quadrotor_body_rates_feel_torque_and_the_gyroscopic_term() -> None:
    m = quadrotor(0.1)
    Ixx, Iyy, Izz = (QUADROTOR_DEFAULTS[k] for k in ("Ixx", "Iyy", "Izz"))
    x = np.zeros(12)
    x[9:12] = [1.0, 2.0, 0.5]
    tau = np.array([0.1, -0.2, 0.05])
    w = x[9:12]
    inertia = np.diag([Ixx, Iyy, Izz])
    expected = np.linalg.solve(inertia, tau - np.cross(w, inertia @ w))
    xn = euler_step(m, x, np.r_[0.0, tau])
    np.testing.assert_allclose((xn[9:12] - w) / 0.1, expected, rtol=1e-12)


def test_unknown_model_or_parameter_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown vehicle kind 'boat'"):
        VehicleKind.of_model("boat")
    with pytest.raises(ValueError, match="unknown quadrotor parameters"):
        quadrotor(0.1, wingspan=2.0)
