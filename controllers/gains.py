"""Decoupled feedback gains: the paper's backward recursion (Proposition 1) at an optimal nominal.

    G_t = L_x + G_{t+1} A_t
    S_t = L_uu + Bᵀ P_{t+1} B (+ Σ_i G_{t+1,i} ∇²_uu F_i: zero for control-affine F)
    K_t = −S_t⁻¹ (Bᵀ P_{t+1} A + Σ_i G_{t+1,i} ∇²_ux F_i)
    P_t = L_xx + Aᵀ P_{t+1} A − K_tᵀ S_t K_t + Σ_i G_{t+1,i} ∇²_xx F_i

`paper` uses these as written. `active-set` gives feedback only to controls whose bound is not
active on the nominal, which is the exact derivative of the constrained optimal policy, and
carries the matching P = Q_xx + Q_xu K + Kᵀ Q_ux + Kᵀ Q_uu K. All derivatives come from CasADi,
mapped over the horizon; the recursion itself is a short loop over small dense matrices.

The recursion is the expansion of the optimal cost-to-go about an *optimum*: gains are computed
only about a plan solved to `Solve_Succeeded` (an acceptable-level stop leaves the first-order
conditions that cancel the open-loop term unmet). A bound counts as active where the control is
on it and its multiplier dominates the distance to it (an interior point method's active-set
indicator: at convergence the multiplier of an active bound tends to its positive limit and the
distance to 0, and the other way round for an inactive one); a control merely near its bound with
a vanishing multiplier stays free. Where the S_t a variant inverts (on the controls it feeds back
through) is not positive definite, K_t is a saddle point of the local model rather than its
minimiser; `Gains.indefinite` records those nodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from tpfc.controllers.planner import Plan, PlanningError
from tpfc.controllers.problem import Problem

Variant = Literal["paper", "active-set"]
VARIANTS: tuple[Variant, ...] = ("paper", "active-set")
ACTIVE_TOL = 1e-4  # a control within this fraction of its range from a bound may be active (an interior
# point iterate stops ~1e-7 inside a strongly active bound, ~1e-3 or more outside an inactive one)


class NotOptimalError(PlanningError):
    """Gains asked for about a plan that is not an optimum (not `Solve_Succeeded`)."""


@dataclass(frozen=True)
class Gains:
    """Feedback about one nominal, valid for t ≥ t0: K (N, m, n), P (N+1, n, n), G (N+1, n)."""

    K: np.ndarray
    P: np.ndarray
    G: np.ndarray
    cost_to_go: np.ndarray  # nominal cost-to-go J̄_t, (N+1,)
    active: np.ndarray  # (N, m) bound active on the nominal
    t0: int
    variant: Variant
    min_eigenvalue: np.ndarray  # (N,) of the S_t inverted (on the fed-back controls); NaN: none inverted

    @property
    def indefinite(self) -> np.ndarray:
        """(N,) where the inverted S_t is not positive definite: K_t is a saddle point there."""
        return np.nan_to_num(self.min_eigenvalue, nan=np.inf) <= 0.0

    @property
    def indefinite_nodes(self) -> list[int]:
        return [int(t) for t in np.flatnonzero(self.indefinite)]

    def predicted_cost_to_go(self, t: int, dx: np.ndarray) -> np.ndarray:
        """Second-order prediction `J̄_t + G_t δx + ½ δxᵀ P_t δx` for a batch δx (M, n)."""
        quad = 0.5 * np.einsum("mi,ij,mj->m", dx, self.P[t], dx)
        return self.cost_to_go[t] + dx @ self.G[t] + quad


class GainComputer:
    """Compiles the derivative functions of one problem once; `compute` runs the recursion."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        N, n, m = problem.N, problem.model.nx, problem.model.nu
        x, u, lam = ca.SX.sym("x", n), ca.SX.sym("u", m), ca.SX.sym("lam", n)
        F = problem.F(x, u)
        ell = problem.stage(x, u)
        first = ca.Function(
            "first",
            [x, u],
            [
                ca.jacobian(F, x),
                ca.jacobian(F, u),
                ca.gradient(ell, x),
                ca.hessian(ell, x)[0],
                ca.jacobian(ca.gradient(ell, u), x),
                ca.hessian(ell, u)[0],
                ca.gradient(ell, u),
            ],
        )
        lf = ca.dot(lam, F)
        second = ca.Function(
            "second",
            [x, u, lam],
            [ca.hessian(lf, x)[0], ca.jacobian(ca.gradient(lf, u), x), ca.hessian(lf, u)[0]],
        )
        term = problem.terminal(x)
        self._first = first.map(N)
        self._second = second.map(N)
        self.terminal_derivatives = ca.Function("term_d", [x], [ca.gradient(term, x), ca.hessian(term, x)[0]])
        self._shape = (N, n, m)

    @staticmethod
    def _blocks(stacked: ca.DM, rows: int, N: int) -> np.ndarray:
        """CasADi's map stacks outputs horizontally: (rows, N·cols) -> (N, rows, cols)."""
        a = np.asarray(stacked)
        return a.reshape(rows, N, -1).transpose(1, 0, 2)

    def expand(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """A, B, L_x, L_xx, L_ux, L_uu, L_u at every node of (x (N+1, n), u (N, m)), each (N, ·, ·)."""
        N, n, m = self._shape
        rows = (n, n, n, n, m, m, m)
        return tuple(self._blocks(o, r, N) for o, r in zip(self._first(x[:N].T, u.T), rows, strict=True))

    def active_bounds(self, plan: Plan) -> np.ndarray:
        """(N, m): where a control bound is active on the plan (module docstring), none before t0."""
        pb = self.problem
        span = pb.u_upper - pb.u_lower
        distance = np.minimum(plan.u - pb.u_lower, pb.u_upper - plan.u)
        active = (distance <= ACTIVE_TOL * span) & (np.abs(plan.lam_u) > np.maximum(distance, 0.0))
        active[: plan.t0] = False
        return active

    def compute(self, plan: Plan, variant: Variant = "paper") -> Gains:
        """Gains about an optimal plan for t = t0..N−1, t0 the plan's start."""
        if variant not in VARIANTS:
            raise ValueError(f"unknown gain variant {variant!r}; expected one of {VARIANTS}")
        if not plan.optimal:
            raise NotOptimalError(plan.status, "gains need an optimum (Solve_Succeeded)", plan.solver)
        x, u, t0 = plan.x, plan.u, plan.t0
        pb = self.problem
        N, n, m = self._shape
        A, B, Lx, Lxx, Lux, Luu, _ = self.expand(x, u)
        Lx = Lx[:, :, 0]
        gN, PN = (np.asarray(o) for o in self.terminal_derivatives(x[N]))
        G = np.zeros((N + 1, n))
        G[N] = gN.ravel()
        for t in range(N - 1, t0 - 1, -1):
            G[t] = Lx[t] + G[t + 1] @ A[t]
        Fxx, Fux, Fuu = (
            self._blocks(o, r, N) for o, r in zip(self._second(x[:N].T, u.T, G[1:].T), (n, m, m), strict=True)
        )
        active = self.active_bounds(plan)
        K = np.zeros((N, m, n))
        P = np.zeros((N + 1, n, n))
        P[N] = PN
        min_eig = np.full(N, np.nan)
        fed = ~active if variant == "active-set" else np.ones_like(active)
        for t in range(N - 1, t0 - 1, -1):
            PA, PB = P[t + 1] @ A[t], P[t + 1] @ B[t]
            Qxx = Lxx[t] + A[t].T @ PA + Fxx[t]
            Qux = Lux[t] + B[t].T @ PA + Fux[t]
            Quu = Luu[t] + B[t].T @ PB + Fuu[t]
            free = fed[t]
            if free.any():
                S = Quu[free][:, free]
                eig, V = np.linalg.eigh(0.5 * (S + S.T))  # S⁻¹ and its definiteness in one factorisation
                min_eig[t] = eig[0]
                K[t, free] = -(V / eig) @ (V.T @ Qux[free])
            Kt = K[t]
            Pt = Qxx + Qux.T @ Kt + Kt.T @ Qux + Kt.T @ Quu @ Kt
            P[t] = 0.5 * (Pt + Pt.T)
        stage = pb.stage_costs(x[:N], u)
        stage[:t0] = 0.0
        ctg = np.r_[np.cumsum(stage[::-1])[::-1], 0.0] + pb.terminal_costs(x[N : N + 1])[0]
        return Gains(K, P, G, ctg, active, t0, variant, min_eig)
