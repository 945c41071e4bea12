"""The multiple-shooting NLP of a problem, in the stage-interleaved layout every backend reads.

Variables `w = [x_0, u_0, x_1, u_1, …, x_{N−1}, u_{N−1}, x_N]` and constraints
`g = [x_0 − x_init, c_0, …, c_{N−1}]`, `c_k = x_{k+1} − x_k − a_k (F(x_k, u_k) − x_k)`: the stage
order lets a structure-exploiting solver (fatrop's Riccati recursion) find the stages by itself,
and Ipopt solves the same NLP. The parameters are `p = [x_init, a, s]`: `a_k ∈ {0, 1}` switches
stage k off (zero cost, `x_{k+1} = x_k`, its controls held at 0), so one compiled NLP serves every
horizon, and `s` scales the objective (for backends that do not scale it themselves).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tpfc.controllers.problem import Problem


class Transcription:
    """The NLP's expressions and the maps between (x, u) arrays and its flat vectors."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        N, n, m = problem.N, problem.model.nx, problem.model.nu
        self.N, self.n, self.m = N, n, m
        X, U = ca.SX.sym("X", n, N + 1), ca.SX.sym("U", m, N)
        x_init, active, scale = ca.SX.sym("x_init", n), ca.SX.sym("active", 1, N), ca.SX.sym("scale")
        step = problem.F.map(N)(X[:, :N], U)
        self.gaps = X[:, 1:] - (X[:, :N] + ca.repmat(active, n, 1) * (step - X[:, :N]))
        self.w = ca.vertcat(ca.vec(ca.vertcat(X[:, :N], U)), X[:, N])
        self.p = ca.vertcat(x_init, active.T, scale)
        self.objective = ca.sum2(active * problem.stage.map(N)(X[:, :N], U)) + problem.terminal(X[:, N])
        self.x_init, self.active = x_init, active.T
        self.nlp = {
            "x": self.w,
            "p": self.p,
            "f": scale * self.objective,
            "g": ca.vertcat(X[:, 0] - x_init, ca.vec(self.gaps)),
        }
        self._gradient = ca.Function(
            "objective_gradient", [self.w, self.p], [ca.gradient(self.objective, self.w)]
        )

    @property
    def n_w(self) -> int:
        return self.N * (self.n + self.m) + self.n

    def pack(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(x (N+1, n), u (N, m)) -> w."""
        return np.r_[np.hstack([x[: self.N], u]).ravel(), x[self.N]]

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """w -> (x (N+1, n), u (N, m))."""
        N, n = self.N, self.n
        stages = w[: N * (n + self.m)].reshape(N, n + self.m)
        return np.vstack([stages[:, :n], w[None, N * (n + self.m) :]]), stages[:, n:].copy()

    def control_part(self, v: np.ndarray) -> np.ndarray:
        """The control entries of a vector shaped like w (a bound multiplier) -> (N, m)."""
        return self.unpack(v)[1]

    def parameters(self, x_init: np.ndarray, t0: int, scale: float = 1.0) -> np.ndarray:
        return np.r_[x_init, np.zeros(t0), np.ones(self.N - t0), scale]

    def bounds(self, t0: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lbw, ubw) of the tail problem from t0, and the control bounds (N, m) they hold."""
        pb, N, n = self.problem, self.N, self.n
        on = (np.arange(N) >= t0)[:, None]
        lbu, ubu = np.where(on, pb.u_lower, 0.0), np.where(on, pb.u_upper, 0.0)
        free = np.full((N + 1, n), np.inf)
        return self.pack(-free, lbu), self.pack(free, ubu), lbu, ubu

    def objective_scale(self, w: np.ndarray, p: np.ndarray, max_gradient: float = 100.0) -> float:
        """Ipopt's gradient-based objective scaling: max_gradient / ‖∇f(w)‖∞, at most 1."""
        g = float(np.max(np.abs(np.asarray(self._gradient(w, p)))))
        return min(1.0, max_gradient / g) if g > 0 else 1.0
