"""Control-affine CasADi models of the paper's three systems (Section VI).

Every model is continuous-time `ẋ = f̄(x) + ḡ(x) u`, discretised by explicit Euler as the paper
does: `F(x, u) = x + dt·(f̄(x) + ḡ(x) u)`. A model also names its "points": the planar or spatial
positions (car, each trailer, quadrotor body) on which obstacle barriers act.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca


@dataclass(frozen=True, kw_only=True)
class Model:
    """A discrete control-affine model with named states, controls and barrier points."""

    name: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    dt: float
    f_bar: ca.Function  # x -> f̄(x), continuous drift
    g_bar: ca.Function  # x -> ḡ(x), continuous input matrix (n_x × n_u)
    points: dict[str, ca.Function]  # name -> (x -> position), 2-D or 3-D
    params: dict[str, float] = field(default_factory=dict)
    hitches: tuple[tuple[int, int], ...] = ()  # state index pairs (i, j): x_i − x_j is a hitch angle

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.control_names)

    @property
    def point_dim(self) -> int:
        return int(next(iter(self.points.values())).size1_out(0))

    def F(self) -> ca.Function:
        """The discrete dynamics `F(x, u) = x + dt (f̄(x) + ḡ(x) u)` as a CasADi function."""
        x = ca.SX.sym("x", self.nx)
        u = ca.SX.sym("u", self.nu)
        xn = x + self.dt * (self.f_bar(x) + ca.mtimes(self.g_bar(x), u))
        return ca.Function("F", [x, u], [xn], ["x", "u"], ["x_next"])


def make_model(
    name: str,
    states: tuple[str, ...],
    controls: tuple[str, ...],
    dt: float,
    *,
    drift: Callable[[ca.SX], ca.SX],
    input_matrix: Callable[[ca.SX], ca.SX],
    points: dict[str, Callable[[ca.SX], ca.SX]],
    params: dict[str, float] | None = None,
    hitches: tuple[tuple[int, int], ...] = (),
) -> Model:
    """A model from its continuous drift f̄(x) and input matrix ḡ(x), given as SX → SX maps."""
    x = ca.SX.sym("x", len(states))
    return Model(
        name=name,
        state_names=states,
        control_names=controls,
        dt=dt,
        f_bar=ca.Function("f_bar", [x], [drift(x)]),
        g_bar=ca.Function("g_bar", [x], [input_matrix(x)]),
        points={k: ca.Function(f"p_{k}", [x], [p(x)]) for k, p in points.items()},
        params=params or {},
        hitches=hitches,
    )


def car(dt: float, L: float = 0.335) -> Model:
    """Car-like robot, state (x, y, θ, φ), control (v, ω) — steering-rate input."""

    def drift(x: ca.SX) -> ca.SX:
        return ca.SX.zeros(4)

    def input_matrix(x: ca.SX) -> ca.SX:
        th, ph = x[2], x[3]
        return ca.vertcat(
            ca.horzcat(ca.cos(th), 0),
            ca.horzcat(ca.sin(th), 0),
            ca.horzcat(ca.tan(ph) / L, 0),
            ca.horzcat(0, 1),
        )

    return make_model(
        "car",
        ("x", "y", "theta", "phi"),
        ("v", "omega"),
        dt,
        drift=drift,
        input_matrix=input_matrix,
        points={"car": lambda x: x[0:2]},
        params={"L": L},
    )


def trailer_positions(x: ca.SX, d1: float, d2: float) -> tuple[ca.SX, ca.SX]:
    """Axle centres of trailer 1 and 2: each sits d behind the hitch on the axle it follows."""
    p1 = ca.vertcat(x[0] - d1 * ca.cos(x[4]), x[1] - d1 * ca.sin(x[4]))
    return p1, p1 - d2 * ca.vertcat(ca.cos(x[5]), ca.sin(x[5]))


def trailers(dt: float, L: float = 0.5, d1: float = 1.0, d2: float = 1.0) -> Model:
    """Car with two trailers, state (x, y, θ, φ, θ1, θ2), control (v, ω)."""

    def drift(x: ca.SX) -> ca.SX:
        return ca.SX.zeros(6)

    def input_matrix(x: ca.SX) -> ca.SX:
        th, ph, t1, t2 = x[2], x[3], x[4], x[5]
        return ca.vertcat(
            ca.horzcat(ca.cos(th), 0),
            ca.horzcat(ca.sin(th), 0),
            ca.horzcat(ca.tan(ph) / L, 0),
            ca.horzcat(0, 1),
            ca.horzcat(ca.sin(th - t1) / d1, 0),
            ca.horzcat(ca.cos(th - t1) * ca.sin(t1 - t2) / d2, 0),
        )

    def trailer(i: int) -> Callable[[ca.SX], ca.SX]:
        return lambda x: trailer_positions(x, d1, d2)[i]

    return make_model(
        "trailers",
        ("x", "y", "theta", "phi", "theta1", "theta2"),
        ("v", "omega"),
        dt,
        drift=drift,
        input_matrix=input_matrix,
        points={"car": lambda x: x[0:2], "trailer1": trailer(0), "trailer2": trailer(1)},
        params={"L": L, "d1": d1, "d2": d2},
        hitches=((2, 4), (4, 5)),  # car–trailer 1, trailer 1–trailer 2
    )


# The paper flies an AR.Drone in Gazebo (tum_simulator), whose URDF reuses hector_quadrotor's
# base link: mass 1.477 kg, I = diag(0.01152, 0.01152, 0.0218) kg·m² (hector_quadrotor_description,
# quadrotor_base.urdf.xacro). Thrust ≤ 20 N and |τ| ≤ 1 N·m are the paper's Table II bounds.
# Arm length, rotor coefficients and drag are this project's choices for a rotor of that class;
# the physics plant reads them from here via the scenario's model parameters.
QUADROTOR_DEFAULTS: dict[str, float] = {
    "mass": 1.477,  # kg
    "Ixx": 0.01152,  # kg m^2
    "Iyy": 0.01152,
    "Izz": 0.0218,
    "kd": 0.1,  # linear drag, N s / m
    "g": 9.81,  # m / s^2
    "arm": 0.18,  # m, rotor centre to body centre
    "kf": 8.5e-6,  # N / (rad/s)^2, rotor thrust coefficient
    "km": 1.4e-7,  # N m / (rad/s)^2, rotor drag-torque coefficient
    "motor_tau": 0.02,  # s, first-order motor lag
}


def euler_rotation(phi: ca.SX, theta: ca.SX, psi: ca.SX) -> ca.SX:
    """Body→world rotation for ZYX (yaw-pitch-roll) Euler angles."""
    cph, sph, cth, sth = ca.cos(phi), ca.sin(phi), ca.cos(theta), ca.sin(theta)
    cps, sps = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(cps * cth, cps * sth * sph - sps * cph, cps * sth * cph + sps * sph),
        ca.horzcat(sps * cth, sps * sth * sph + cps * cph, sps * sth * cph - cps * sph),
        ca.horzcat(-sth, cth * sph, cth * cph),
    )


def quadrotor(dt: float, **overrides: float) -> Model:
    """12-state quadrotor: p, Euler (φ, θ, ψ), world velocity v, body rates ω; u = (T, τx, τy, τz).

    ṗ = v, v̇ = g + (R(η)·(0, 0, T) − k_d v)/m, η̇ = J_w(η)⁻¹ ω, ω̇ = I⁻¹(τ − ω × Iω).
    The gyroscopic term depends on the state only, so the model stays control-affine.
    """
    unknown = set(overrides) - set(QUADROTOR_DEFAULTS)
    if unknown:
        raise ValueError(f"unknown quadrotor parameters: {sorted(unknown)}")
    prm = {**QUADROTOR_DEFAULTS, **overrides}
    m, kd, grav = prm["mass"], prm["kd"], prm["g"]
    inertia = ca.diag(ca.vertcat(prm["Ixx"], prm["Iyy"], prm["Izz"]))
    inertia_inv = ca.diag(ca.vertcat(1 / prm["Ixx"], 1 / prm["Iyy"], 1 / prm["Izz"]))

    def euler_rate_map(eta: ca.SX) -> ca.SX:
        """J_w(η)⁻¹: body rates → Euler-angle rates (ZYX)."""
        phi, theta = eta[0], eta[1]
        return ca.vertcat(
            ca.horzcat(1, ca.sin(phi) * ca.tan(theta), ca.cos(phi) * ca.tan(theta)),
            ca.horzcat(0, ca.cos(phi), -ca.sin(phi)),
            ca.horzcat(0, ca.sin(phi) / ca.cos(theta), ca.cos(phi) / ca.cos(theta)),
        )

    def drift(x: ca.SX) -> ca.SX:
        eta, v, w = x[3:6], x[6:9], x[9:12]
        gyro = -ca.mtimes(inertia_inv, ca.cross(w, ca.mtimes(inertia, w)))
        return ca.vertcat(v, ca.mtimes(euler_rate_map(eta), w), ca.vertcat(0, 0, -grav) - kd * v / m, gyro)

    def input_matrix(x: ca.SX) -> ca.SX:
        rot = euler_rotation(x[3], x[4], x[5])
        g = ca.SX.zeros(12, 4)
        g[6:9, 0] = rot[:, 2] / m
        g[9:12, 1:4] = inertia_inv
        return g

    states = ("x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "wx", "wy", "wz")
    return make_model(
        "quadrotor",
        states,
        ("thrust", "tau_x", "tau_y", "tau_z"),
        dt,
        drift=drift,
        input_matrix=input_matrix,
        points={"body": lambda x: x[0:3]},
        params=prm,
    )


@dataclass(frozen=True)
class Builder:
    """A bundled model: `build(dt, **params)`, and the parameters a scenario may set."""

    build: Callable[..., Model]
    params: frozenset[str]

    @classmethod
    def of_keywords(cls, build: Callable[..., Model]) -> Builder:
        """A builder `(dt, p=default, …)` whose keyword parameters are the model's parameters."""
        return cls(build, frozenset(list(inspect.signature(build).parameters)[1:]))


# the bundled models' builders (the application's vehicle kinds name them)
CAR = Builder.of_keywords(car)
TRAILERS = Builder.of_keywords(trailers)
QUADROTOR = Builder(quadrotor, frozenset(QUADROTOR_DEFAULTS))
