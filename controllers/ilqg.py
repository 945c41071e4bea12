"""iLQG (Tassa, Erez & Todorov 2012, "Synthesis and stabilization of complex behaviors through
online trajectory optimization"), the paper's third baseline, with control-limited backward
passes (Tassa, Mansard & Todorov 2014, "Control-limited differential dynamic programming").

Linear dynamics and quadratic cost expansions (no second-order dynamics terms), the
regularisation schedule λ ×/÷ 1.6 with its own factor dλ (λ_min 1e-6, λ_max 1e10) added to
V_xx (a quadratic penalty on state deviations), a backtracking line search over
α ∈ 10^linspace(0, −3, 11) accepting on the actual/expected reduction ratio, bounds handled by a
projected-Newton box QP. The feedback is the K of a last backward pass at the converged
trajectory with λ = 0 (the regularised K of the last iteration if that pass is not positive
definite), so that on a linear-quadratic problem it is exactly the LQR gain.

As a baseline (`ILQGPolicy`) iLQG starts from the NLP optimum that Ipopt reaches from the
scenario's guess, not from the guess itself. From car-paper's guess iLQG creeps: the barriers'
Hessians leave V_xx indefinite, λ stays high, and after hundreds of iterations it stops on its
relative tolerance short of Ipopt's optimum, at a point from which Ipopt reaches that optimum again
(no local optimum: a raised cap would not help). Started at the optimum, iLQG confirms it (one
iteration on every bundled scenario), so its closed loop differs from T-PFC's by the feedback
alone — the comparison the paper's theory speaks of. Its planning time counts Ipopt's solve and
its own iterations.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tpfc.controllers.feedback import AffineFeedback
from tpfc.controllers.gains import GainComputer
from tpfc.controllers.planner import Plan, Planner
from tpfc.controllers.problem import Problem
from tpfc.controllers.tlqr import lqr_gains

LAMBDA_FACTOR, LAMBDA_MIN, LAMBDA_MAX = 1.6, 1e-6, 1e10
ALPHAS = 10.0 ** np.linspace(0, -3, 11)
TOL_FUN, TOL_GRAD, Z_MIN = 1e-7, 1e-4, 0.0
CONVERGED = ("gradient", "tolerance")  # the stopping reasons that mean a local optimum
Law = Callable[[int, np.ndarray], np.ndarray]  # (t, states (B, n)) -> controls (B, m) before clipping


@dataclass(frozen=True, kw_only=True)
class ILQGResult:
    """iLQG's converged trajectory x (N+1, n), u (N, m), its feedback K (N, m, n), and how it stopped."""

    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    cost: float
    iterations: int
    converged: bool
    reason: str
    time_s: float


def box_qp(
    H: np.ndarray, g: np.ndarray, lower: np.ndarray, upper: np.ndarray, *, x0: np.ndarray, iters: int = 100
) -> tuple[np.ndarray, np.ndarray] | None:
    """min ½xᵀHx + gᵀx on lower ≤ x ≤ upper by projected Newton; (x, free mask), None if H_ff ⋡ 0."""
    x = np.clip(x0, lower, upper)
    value = lambda z: 0.5 * z @ H @ z + g @ z  # noqa: E731
    free = np.ones(len(x), dtype=bool)
    for _ in range(iters):
        grad = g + H @ x
        clamped = ((x <= lower) & (grad > 0)) | ((x >= upper) & (grad < 0))
        free = ~clamped
        if not free.any():
            break
        try:
            np.linalg.cholesky(H[np.ix_(free, free)])
        except np.linalg.LinAlgError:
            return None
        if np.linalg.norm(grad[free]) < 1e-8:
            break
        step_dir = np.zeros_like(x)
        rhs = g[free] + H[np.ix_(free, clamped)] @ x[clamped]
        step_dir[free] = -np.linalg.solve(H[np.ix_(free, free)], rhs) - x[free]
        slope = step_dir @ grad
        if slope >= -1e-14:
            break
        step, old = 1.0, value(x)
        while step > 1e-12:
            cand = np.clip(x + step * step_dir, lower, upper)
            if value(cand) - old <= 0.1 * step * slope:
                break
            step *= 0.6
        else:
            break
        x = cand
    return x, free


class ILQG:
    """Control-limited iLQG on a Problem, started from an initial guess of the controls."""

    def __init__(self, problem: Problem, max_iter: int = 500) -> None:
        self.problem, self.max_iter = problem, max_iter
        self.derivatives = GainComputer(problem)

    def rollout(self, x0: np.ndarray, batch: int, law: Law) -> tuple[np.ndarray, np.ndarray]:
        """`batch` trajectories from x0 under a feedback law, its controls clipped to the bounds:
        states (B, N+1, n) and controls (B, N, m)."""
        pb = self.problem
        X = np.empty((batch, pb.N + 1, pb.model.nx))
        U = np.empty((batch, pb.N, pb.model.nu))
        X[:, 0] = x0
        for t in range(pb.N):
            U[:, t] = pb.clip(law(t, X[:, t]))
            X[:, t + 1] = pb.step(X[:, t], U[:, t])
        return X, U

    def forward(
        self, x0: np.ndarray, trajectory: tuple[np.ndarray, np.ndarray], k: np.ndarray, K: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Every step size α of the line search at once: the roll-outs of u_t + α k_t + K_t (x − x_t)
        about the current trajectory (x, u)."""
        x, u = trajectory
        return self.rollout(x0, len(ALPHAS), lambda t, X: u[t] + ALPHAS[:, None] * k[t] + (X - x[t]) @ K[t].T)

    def _backward(
        self, x: np.ndarray, u: np.ndarray, lam: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Feedforward k, gains K and the expected reduction's terms (dV); None if Q_uu ⋡ 0."""
        pb = self.problem
        N, n = x.shape[0] - 1, x.shape[1]
        A, B, Lx, Lxx, Lux, Luu, Lu = self.derivatives.expand(x, u)
        gN, PN = (np.asarray(o) for o in self.derivatives.terminal_derivatives(x[N]))
        Vx, Vxx = gN.ravel(), PN
        k, K = np.zeros_like(u), np.zeros((N, u.shape[1], n))
        dV = np.zeros(2)
        for t in range(N - 1, -1, -1):
            Qx = Lx[t, :, 0] + A[t].T @ Vx
            Qu = Lu[t, :, 0] + B[t].T @ Vx
            Qxx = Lxx[t] + A[t].T @ Vxx @ A[t]
            Vreg = Vxx + lam * np.eye(n)
            Quu = Luu[t] + B[t].T @ Vreg @ B[t]
            Qux = Lux[t] + B[t].T @ Vreg @ A[t]
            solved = box_qp(Quu, Qu, pb.u_lower - u[t], pb.u_upper - u[t], x0=k[min(t + 1, N - 1)])
            if solved is None:
                return None
            k[t], free = solved
            if free.any():
                K[t, free] = -np.linalg.solve(Quu[np.ix_(free, free)], Qux[free])
            Quu_true = Luu[t] + B[t].T @ Vxx @ B[t]
            Qux_true = Lux[t] + B[t].T @ Vxx @ A[t]
            dV += [k[t] @ Qu, 0.5 * k[t] @ Quu_true @ k[t]]
            Vx = Qx + K[t].T @ Quu_true @ k[t] + K[t].T @ Qu + Qux_true.T @ k[t]
            Vxx = Qxx + K[t].T @ Quu_true @ K[t] + K[t].T @ Qux_true + Qux_true.T @ K[t]
            Vxx = 0.5 * (Vxx + Vxx.T)
        return k, K, dV

    def track(
        self, x0: np.ndarray, x_guess: np.ndarray, u_guess: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Roll the guess out under an LQR tracker of it (Q = 100 I, R = I): a feasible first iterate that
        follows the guess's path, where its raw controls alone would drift off it."""
        pb = self.problem
        A, B = self.derivatives.expand(x_guess, u_guess)[:2]
        n, m = pb.model.nx, pb.model.nu
        K = lqr_gains(A, B, Q=100 * np.eye(n), R=np.eye(m), Qf=100 * np.eye(n))
        X, U = self.rollout(x0, 1, lambda t, X: u_guess[t] + K[t] @ (X[0] - x_guess[t]))
        return X[0], U[0]

    def solve(self, x0: np.ndarray, guess: tuple[np.ndarray, np.ndarray]) -> ILQGResult:
        """From the planner's initial guess (x, u), tracked into a feasible first trajectory."""
        pb, start = self.problem, time.perf_counter()
        x, u = self.track(x0, *guess)
        cost = float(pb.trajectory_cost(x[None], u[None])[0])
        lam, dlam = 1.0, 1.0
        K = np.zeros((pb.N, pb.model.nu, pb.model.nx))
        reason, it = "max_iter", 0
        for it in range(1, self.max_iter + 1):  # noqa: B007 - the count is reported after the loop
            back = None
            while back is None:
                back = self._backward(x, u, lam)
                if back is None:
                    dlam = max(dlam * LAMBDA_FACTOR, LAMBDA_FACTOR)
                    lam = max(lam * dlam, LAMBDA_MIN)
                    if lam > LAMBDA_MAX:
                        reason = "lambda_max"
                        break
            if back is None:
                break
            k, K_new, dV = back
            grad = np.mean(np.max(np.abs(k) / (np.abs(u) + 1), axis=1))
            if grad < TOL_GRAD and lam < 1e-5:
                K, reason = K_new, "gradient"
                break
            X, U = self.forward(x0, (x, u), k, K_new)
            with np.errstate(all="ignore"):
                costs = pb.trajectory_cost(X, U)
            expected = -ALPHAS * (dV[0] + ALPHAS * dV[1])
            ratio = np.where(expected > 0, (cost - costs) / expected, np.sign(cost - costs))
            ok = np.flatnonzero(np.isfinite(costs) & (ratio > Z_MIN))
            if ok.size:
                best = int(ok[0])  # the largest step that the ratio accepts
                improvement = cost - costs[best]
                x, u, cost, K = X[best], U[best], float(costs[best]), K_new
                dlam = min(dlam / LAMBDA_FACTOR, 1 / LAMBDA_FACTOR)
                lam = lam * dlam if lam * dlam > LAMBDA_MIN else 0.0
                if improvement < TOL_FUN * abs(cost):
                    reason = "tolerance"
                    break
            else:
                dlam = max(dlam * LAMBDA_FACTOR, LAMBDA_FACTOR)
                lam = max(lam * dlam, LAMBDA_MIN)
                if lam > LAMBDA_MAX:
                    reason = "lambda_max"
                    break
        final = self._backward(x, u, 0.0)  # the converged trajectory's gains, unregularised
        if final is not None:
            K = final[1]
        return ILQGResult(
            x=x,
            u=u,
            K=K,
            cost=cost,
            iterations=it,
            converged=reason in CONVERGED,
            reason=reason,
            time_s=time.perf_counter() - start,
        )


class ILQGPolicy(AffineFeedback):
    """iLQG's own trajectory and final-iteration gains as the feedback policy; it never replans.

    It starts at the NLP optimum from the guess (module docstring), so its nominal is the same
    optimum as T-PFC's and its feedback is what a comparison measures."""

    def __init__(
        self,
        problem: Problem,
        guess: tuple[np.ndarray, np.ndarray],
        max_iter: int = 500,
        planner: Planner | None = None,
        *,
        name: str = "iLQG",
    ) -> None:
        super().__init__(problem, guess, name)
        self.solver = ILQG(problem, max_iter)
        self.planner = planner or Planner(problem)

    def build(self) -> None:
        """Compile the planner that finds iLQG's start (its derivative functions exist already)."""
        self.planner.build()

    def plan(self, x0: np.ndarray) -> None:
        """Ipopt from the guess, then iLQG from that optimum: its trajectory is the nominal, its last
        backward pass's K the gains; the planning time counts both solves."""
        start = self.planner.solve(x0, guess=self.guess)
        r = self.solver.solve(x0, (start.x, start.u))  # its gains come with its solve: gain_time_s stays 0
        plan = Plan(
            x=r.x,
            u=r.u,
            t0=0,
            cost=r.cost,
            status=r.reason,
            iterations=r.iterations,
            solve_time_s=start.solve_time_s + r.time_s,
            lam_g=np.zeros(self.problem.model.nx),
            lam_u=np.zeros_like(r.u),
            solver="ilqg",
        )
        self._set_nominal(plan, r.K)
