"""Decoupled feedback gains: the paper's backward recursion (Proposition 1) at an optimal nominal.

    G_t = L_x + G_{t+1} A_t
    S_t = L_uu + Bᵀ P_{t+1} B (+ Σ_i G_{t+1,i} ∇²_uu F_i: zero for control-affine F)
    K_t = −S_t⁻¹ (Bᵀ P_{t+1} A + Σ_i G_{t+1,i} ∇²_ux F_i)
    P_t = L_xx + Aᵀ P_{t+1} A − K_tᵀ S_t K_t + Σ_i G_{t+1,i} ∇²_xx F_i

`paper` uses these as written. `active-set` gives feedback only to controls whose bound is not
active on the nominal, which is the exact derivative of the constrained optimal policy, and
carries the matching P = Q_xx + Q_xu K + Kᵀ Q_ux + Kᵀ Q_uu K. All derivatives come from CasADi,
mapped over the horizon; the recursion itself is a short loop over small dense matrices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from tpfc.controllers.problem import Problem

Variant = Literal["paper", "active-set"]
VARIANTS: tuple[Variant, ...] = ("paper", "active-set")
ACTIVE_TOL = 1e-4  # a control within this fraction of its range from a bound counts as active (Ipopt stops
# an interior-point iterate ~1e-5 inside a strongly active bound)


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

    def compute(self, x: np.ndarray, u: np.ndarray, variant: Variant = "paper", t0: int = 0) -> Gains:
        """Gains about the nominal (x (N+1, n), u (N, m)) for t = t0..N−1."""
        if variant not in VARIANTS:
            raise ValueError(f"unknown gain variant {variant!r}; expected one of {VARIANTS}")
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
        span = pb.u_upper - pb.u_lower
        active = (u <= pb.u_lower + ACTIVE_TOL * span) | (u >= pb.u_upper - ACTIVE_TOL * span)
        active[:t0] = False
        K = np.zeros((N, m, n))
        P = np.zeros((N + 1, n, n))
        P[N] = PN
        for t in range(N - 1, t0 - 1, -1):
            Pn = P[t + 1]
            Qxx = Lxx[t] + A[t].T @ Pn @ A[t] + Fxx[t]
            Qux = Lux[t] + B[t].T @ Pn @ A[t] + Fux[t]
            Quu = Luu[t] + B[t].T @ Pn @ B[t] + Fuu[t]
            free = ~active[t] if variant == "active-set" else np.ones(m, dtype=bool)
            if free.any():
                K[t, free] = -np.linalg.solve(Quu[np.ix_(free, free)], Qux[free])
            Kt = K[t]
            Pt = Qxx + Qux.T @ Kt + Kt.T @ Qux + Kt.T @ Quu @ Kt
            P[t] = 0.5 * (Pt + Pt.T)
        stage = pb.stage_costs(x[:N], u)
        stage[:t0] = 0.0
        ctg = np.r_[np.cumsum(stage[::-1])[::-1], 0.0] + pb.terminal_costs(x[N : N + 1])[0]
        return Gains(K=K, P=P, G=G, cost_to_go=ctg, active=active, t0=t0, variant=variant)
