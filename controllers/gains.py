"""Decoupled feedback gains: the paper's backward recursion (Proposition 1) at an optimal nominal.

    G_t = L_x + G_{t+1} A_t
    S_t = L_uu + Bᵀ P_{t+1} B (+ Σ_i G_{t+1,i} ∇²_uu F_i: zero for control-affine F)
    K_t = −S_t⁻¹ (Bᵀ P_{t+1} A + Σ_i G_{t+1,i} ∇²_ux F_i)
    P_t = L_xx + Aᵀ P_{t+1} A − K_tᵀ S_t K_t + Σ_i G_{t+1,i} ∇²_xx F_i

`paper` uses these as written. `active-set` gives feedback only to controls whose bound is not
active on the nominal, which is the exact derivative of the constrained optimal policy, and
carries the matching P = Q_xx + Q_xu K + Kᵀ Q_ux + Kᵀ Q_uu K. One backward step — the node's
derivatives from CasADi and the recursion on them — is a single SX function, accumulated over the
nodes N−1 … t0 (`mapaccum`, in reverse): a replan's gains run no Python per node, and of the nodes
before t0, which the gains never use, at most a quarter of the horizon is evaluated (the compiled
lengths are the horizon's quarters, padded with the nodes below t0 and their results dropped).
The step feeds back the controls of a 0/1 mask `f` by solving `(D Q_uu D + I − D) k = D Q_ux`,
`D = diag(f)`: the free block's system padded with identity rows, so that one compiled step serves
both variants and every active set. S_t's eigenvalues (its definiteness) are taken afterwards, in
one batched call per active set.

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
LENGTHS = 4  # the recursion is compiled for this many tail lengths, N/4 … N (a few to keep the build short)
ACTIVE_TOL = 1e-4  # a control within this fraction of its range from a bound may be active (an interior
# point iterate stops ~1e-7 inside a strongly active bound, ~1e-3 or more outside an inactive one)


class NotOptimalError(PlanningError):
    """Gains asked for about a plan that is not an optimum (not `Solve_Succeeded`)."""


@dataclass(frozen=True, kw_only=True)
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


def predicted_change(G: np.ndarray, half_P: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """`G_t δx + ½ δxᵀ P_t δx`, the second-order change of the cost-to-go at deviations δx (M, n)
    from the nominal, for co-states G (M, n) and halved Hessians ½P (M, n, n) (one per episode, or
    one of each broadcast over the batch): the replanning rule's prediction, evaluated on every
    step of an episode, so it is one product `δx · (½P δx + G)` of matmuls with ½P halved by the
    caller once per nominal rather than per step."""
    quad = half_P @ dx[..., None]
    return (dx[..., None, :] @ (quad + G[..., None]))[..., 0, 0]


class GainComputer:
    """Compiles the derivative functions of one problem once; `compute` runs the recursion."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        N, n, m = problem.N, problem.model.nx, problem.model.nu
        x, u = ca.SX.sym("x", n), ca.SX.sym("u", m)
        F = problem.F(x, u)
        ell = problem.stage(x, u)
        A, B = ca.jacobian(F, x), ca.jacobian(F, u)
        Lx, Lxx, Luu = ca.gradient(ell, x), ca.hessian(ell, x)[0], ca.hessian(ell, u)[0]
        Lux = ca.jacobian(ca.gradient(ell, u), x)
        self._first = ca.Function("first", [x, u], [A, B, Lx, Lxx, Lux, Luu, ca.gradient(ell, u)]).map(N)
        term = problem.terminal(x)
        self.terminal_derivatives = ca.Function("term_d", [x], [ca.gradient(term, x), ca.hessian(term, x)[0]])
        self._step = self._backward_step(x, u, F, A=A, B=B, stage=(Lx, Lxx, Lux, Luu))
        lengths = {-(-N * j // LENGTHS) for j in range(1, LENGTHS + 1)}
        self._tails = {k: self._step.mapaccum("backward", k, 2) for k in lengths}
        self._shape = (N, n, m)

    @staticmethod
    def _backward_step(
        x: ca.SX, u: ca.SX, F: ca.SX, *, A: ca.SX, B: ca.SX, stage: tuple[ca.SX, ...]
    ) -> ca.Function:
        """(G_{t+1}, P_{t+1}, x_t, u_t, fed mask) -> (G_t, P_t, K_t, Q_uu,t): Proposition 1 at one node."""
        n, m = x.shape[0], u.shape[0]
        G1, P1, fed = ca.SX.sym("G1", n), ca.SX.sym("P1", n, n), ca.SX.sym("fed", m)
        Lx, Lxx, Lux, Luu = stage
        lf = ca.dot(G1, F)  # Σ_i G_{t+1,i} F_i: its Hessians are the second-order dynamics terms
        PA, PB = P1 @ A, P1 @ B
        Qxx = Lxx + A.T @ PA + ca.hessian(lf, x)[0]
        Qux = Lux + B.T @ PA + ca.jacobian(ca.gradient(lf, u), x)
        Quu = Luu + B.T @ PB + ca.hessian(lf, u)[0]
        D = ca.diag(fed)
        K = -(D @ ca.solve(D @ Quu @ D + ca.diag(1 - fed), D @ Qux))  # rows of held controls exactly 0
        P = Qxx + Qux.T @ K + K.T @ Qux + K.T @ Quu @ K
        return ca.Function("backward_step", [G1, P1, x, u, fed], [Lx + A.T @ G1, 0.5 * (P + P.T), K, Quu])

    def _recursion(self, nodes: int) -> tuple[int, ca.Function]:
        """The shortest compiled recursion over at least `nodes` nodes, and its length."""
        length = min(k for k in self._tails if k >= nodes)
        return length, self._tails[length]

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
        active = self.active_bounds(plan)
        fed = ~active if variant == "active-set" else np.ones_like(active)
        gN, PN = (np.asarray(o) for o in self.terminal_derivatives(x[N]))
        tail, (length, recursion) = N - t0, self._recursion(N - t0)
        run = slice(N - 1, N - 1 - length if length < N else None, -1)  # N−1 … t0 and padding below
        G_out, P_out, K_out, Quu_out = recursion(gN, PN, x[run].T, u[run].T, fed[run].T.astype(float))
        back = slice(N - 1, t0 - 1 if t0 > 0 else None, -1)  # nodes N−1 … t0, the order of the recursion
        G, P, K = np.zeros((N + 1, n)), np.zeros((N + 1, n, n)), np.zeros((N, m, n))
        G[N], P[N] = gN.ravel(), PN
        G[back] = np.asarray(G_out)[:, :tail].T
        P[back] = self._blocks(P_out, n, length)[:tail]
        K[back] = self._blocks(K_out, m, length)[:tail]
        min_eig = np.full(N, np.nan)
        Quu = np.zeros((N, m, m))
        Quu[back] = self._blocks(Quu_out, m, length)[:tail]
        for pattern in np.unique(fed[t0:], axis=0):  # S_t = Q_uu on the fed controls, per active set
            nodes = t0 + np.flatnonzero((fed[t0:] == pattern).all(axis=1))
            if pattern.any():
                S = Quu[nodes][:, pattern][:, :, pattern]
                min_eig[nodes] = np.linalg.eigvalsh(0.5 * (S + S.transpose(0, 2, 1)))[:, 0]
        stage = pb.stage_costs(x[:N], u)
        stage[:t0] = 0.0
        ctg = np.r_[np.cumsum(stage[::-1])[::-1], 0.0] + pb.terminal_costs(x[N : N + 1])[0]
        return Gains(
            K=K, P=P, G=G, cost_to_go=ctg, active=active, t0=t0, variant=variant, min_eigenvalue=min_eig
        )
