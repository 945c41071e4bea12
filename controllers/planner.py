"""The open-loop planner: one multiple-shooting NLP solved by Ipopt, reused for every horizon.

The NLP always has N stages. A parameter vector `active` switches the first `t0` stages off
(their dynamics become `x_{k+1} = x_k`, their cost zero, their controls fixed at 0), so that
replanning from time t0 — T-PFC's replans and NMPC's shrinking horizon — solves the tail
problem with the same compiled solver, and the tail keeps absolute time indices t0..N.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from tpfc.controllers.problem import Problem

ACCEPTED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
IpoptOptions = dict[str, str | float]
IPOPT_DEFAULTS: IpoptOptions = {"tol": 1e-8, "max_iter": 3000, "print_level": 0, "sb": "yes"}
WARM_START: IpoptOptions = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "mu_init": 1e-5,
}


class PlanningError(RuntimeError):
    """Ipopt did not return a usable plan; the message carries its status."""

    def __init__(self, status: str, detail: str = "") -> None:
        super().__init__(f"planner failed: Ipopt status {status}{': ' + detail if detail else ''}")
        self.status = status


@dataclass(frozen=True)
class Plan:
    """A solved nominal from time t0: x (N+1, n), u (N, m); entries before t0 are padding."""

    x: np.ndarray
    u: np.ndarray
    t0: int
    cost: float
    status: str
    iterations: int
    solve_time_s: float
    lam_g: np.ndarray  # constraint multipliers (CasADi's sign: Lagrangian f + λᵀg)
    lam_x: np.ndarray  # bound multipliers of the decision variables

    @property
    def initial_multiplier(self) -> np.ndarray:
        """Multiplier of the constraint `x_0 = x_init`; the co-state G_0 equals its negative."""
        return self.lam_g[: self.x.shape[1]]


class Planner:
    """Builds the NLP once; `solve` plans from any state at any start time t0."""

    def __init__(self, problem: Problem, ipopt: IpoptOptions | None = None) -> None:
        self.problem = problem
        self.ipopt = {**IPOPT_DEFAULTS, **(ipopt or {})}
        N, n, m = problem.N, problem.model.nx, problem.model.nu
        X, U = ca.SX.sym("X", n, N + 1), ca.SX.sym("U", m, N)
        x_init, active = ca.SX.sym("x_init", n), ca.SX.sym("active", 1, N)
        step = problem.F.map(N)(X[:, :N], U)
        stage = problem.stage.map(N)(X[:, :N], U)
        shooting = X[:, 1:] - (X[:, :N] + ca.repmat(active, n, 1) * (step - X[:, :N]))
        self._nlp = {
            "x": ca.vertcat(ca.vec(X), ca.vec(U)),
            "p": ca.vertcat(x_init, active.T),
            "f": ca.sum2(active * stage) + problem.terminal(X[:, N]),
            "g": ca.vertcat(X[:, 0] - x_init, ca.vec(shooting)),
        }
        self._n_x_vars = n * (N + 1)

    def _build(self, warm: bool) -> ca.Function:
        opts = {**self.ipopt, **(WARM_START if warm else {})}
        return ca.nlpsol("tpfc_nlp", "ipopt", self._nlp, {"ipopt": opts, "print_time": False})

    def build(self) -> None:
        """Compile both solvers now (the cold one plans, the warm one replans), so that no solve's
        time includes a compilation."""
        _ = self._cold, self._warm

    @cached_property
    def _cold(self) -> ca.Function:
        return self._build(warm=False)

    @cached_property
    def _warm(self) -> ca.Function:
        return self._build(warm=True)

    def solve(
        self,
        x_init: np.ndarray,
        t0: int = 0,
        guess: tuple[np.ndarray, np.ndarray] | None = None,
        warm: Plan | None = None,
    ) -> Plan:
        """Plan from `x_init` at time `t0`; `guess` is (x, u) primal, `warm` a previous plan."""
        pb = self.problem
        N, n, m = pb.N, pb.model.nx, pb.model.nu
        x_init = np.asarray(x_init, dtype=float)
        if not np.all(np.isfinite(x_init)):
            raise PlanningError("Invalid_Initial_State", f"non-finite start state {x_init}")
        if not 0 <= t0 < N:
            raise ValueError(f"t0 must be in [0, {N}), got {t0}")
        active = np.r_[np.zeros(t0), np.ones(N - t0)]
        lbu = np.where(active[:, None] > 0, pb.u_lower, 0.0)
        ubu = np.where(active[:, None] > 0, pb.u_upper, 0.0)
        lbx = np.r_[np.full(self._n_x_vars, -np.inf), lbu.ravel()]
        ubx = np.r_[np.full(self._n_x_vars, np.inf), ubu.ravel()]
        args: dict[str, np.ndarray | float] = {
            "p": np.r_[x_init, active],
            "lbx": lbx,
            "ubx": ubx,
            "lbg": 0,
            "ubg": 0,
        }
        if warm is not None:
            xs, us = warm.x.copy(), warm.u.copy()
            args["lam_g0"], args["lam_x0"] = warm.lam_g, warm.lam_x
        elif guess is not None:
            xs, us = np.array(guess[0], dtype=float), np.array(guess[1], dtype=float)
        else:
            xs, us = np.tile(x_init, (N + 1, 1)), np.zeros((N, m))
        xs[: t0 + 1], us[:t0] = x_init, 0.0
        args["x0"] = np.r_[xs.ravel(), np.clip(us, lbu, ubu).ravel()]
        solver = self._warm if warm is not None else self._cold
        start = time.perf_counter()
        sol = solver(**args)
        elapsed = time.perf_counter() - start
        stats = solver.stats()
        status = str(stats["return_status"])
        w = np.asarray(sol["x"]).ravel()
        if status not in ACCEPTED or not np.all(np.isfinite(w)):
            raise PlanningError(status, f"after {stats['iter_count']} iterations from t0={t0}")
        return Plan(
            x=w[: self._n_x_vars].reshape(N + 1, n),
            u=w[self._n_x_vars :].reshape(N, m),
            t0=t0,
            cost=float(sol["f"]),
            status=status,
            iterations=int(stats["iter_count"]),
            solve_time_s=elapsed,
            lam_g=np.asarray(sol["lam_g"]).ravel(),
            lam_x=np.asarray(sol["lam_x"]).ravel(),
        )
