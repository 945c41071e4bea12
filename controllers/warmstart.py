"""The first-order prediction of a re-solved optimum, as a replan's warm start.

From a state x_t off the nominal, the feedback `u = ū + K (x − x̄)` rolled out through the model
is the new optimum's primal to first order (the active-set K is the exact derivative of the
optimal policy), and the co-state expansion `G + P δx` is its multipliers': the dynamics
multiplier of the gap that ends at x_{k+1} is −(G_{k+1} + P_{k+1} δx_{k+1}) in CasADi's sign.
Starting the solver there instead of at the nominal itself leaves it only the second-order
remainder to correct, which roughly halves a replan's iterations.

A replan that takes over k steps after it was triggered plans from where the vehicle will be
then: `ahead` rolls the applied feedback law out k steps through the noise-free model, the very
steps the vehicle takes under the current nominal while the replan is solved.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from tpfc.controllers.planner import Plan
from tpfc.controllers.problem import Problem


def ahead(
    problem: Problem, x: np.ndarray, t: int, *, steps: int, nominal: tuple[np.ndarray, ...]
) -> np.ndarray:
    """The state `steps` periods after x_t = x under the feedback law about `nominal` = (x̄ (N+1, n),
    ū (N, m), K (N, m, n)), on the noise-free model (the plant's own step and clipping)."""
    x_bar, u_bar, K = nominal
    X = np.asarray(x, dtype=float)[None]
    for s in range(t, t + steps):
        U = problem.clip(u_bar[s] + K[s] @ (X[0] - x_bar[s]))
        X = problem.step(X, U[None])
    return X[0]


class FirstOrderStart:
    """Compiles the closed-loop rollout of one problem once; `predict` builds a warm start."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        N, n, m = problem.N, problem.model.nx, problem.model.nu
        x, u_bar, x_bar, K = (
            ca.SX.sym("x", n),
            ca.SX.sym("u_bar", m),
            ca.SX.sym("x_bar", n),
            ca.SX.sym("K", m, n),
        )
        u = ca.fmin(ca.fmax(u_bar + K @ (x - x_bar), problem.u_lower), problem.u_upper)
        step = ca.Function("closed_loop", [x, u_bar, x_bar, ca.vec(K)], [problem.F(x, u), u])
        self._rollout = step.mapaccum(N)

    def predict(
        self, nominal: Plan, x: np.ndarray, t: int, *, K: np.ndarray, G: np.ndarray, P: np.ndarray
    ) -> Plan:
        """The nominal's tail from t re-predicted from x_t = x under gains K (N, m, n), co-state
        G (N+1, n) and cost-to-go Hessian P (N+1, n, n) about it."""
        N, n = self.problem.N, self.problem.model.nx
        pad = t  # the rollout runs N steps; the t past the horizon are discarded
        u_bar = np.vstack([nominal.u[t:], np.zeros((pad, nominal.u.shape[1]))])
        x_bar = np.vstack([nominal.x[t:N], np.zeros((pad, n))])
        gains = np.concatenate([K[t:], np.zeros((pad, *K.shape[1:]))]).transpose(0, 2, 1).reshape(N, -1)
        X, U = (np.asarray(o) for o in self._rollout(x, u_bar.T, x_bar.T, gains.T))
        xs, us = nominal.x.copy(), nominal.u.copy()
        xs[t], xs[t + 1 :], us[t:] = x, X[:, : N - t].T, U[:, : N - t].T
        dx = xs[t:] - nominal.x[t:]
        lam_g = nominal.lam_g.copy()  # [x_0 = x_init, gap 0 … gap N−1]; gap k ends at x_{k+1}
        lam_g[t * n :] = -(G[t:] + np.einsum("kij,kj->ki", P[t:], dx)).ravel()
        return dataclasses.replace(nominal, x=xs, u=us, lam_g=lam_g)
