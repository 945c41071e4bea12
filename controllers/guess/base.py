"""What every guess strategy returns or raises: a ranked candidate, or an error naming the tries."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpfc.controllers.problem import Problem


class GuessError(RuntimeError):
    """No initial guess could be built; the message names every strategy tried and why it failed."""


@dataclass(frozen=True, kw_only=True)
class Candidate:
    """A starting point for Ipopt, x (N+1, n) and u (N, m), with what made it; `proxy` is the
    problem's own cost of the guess itself, which ranks candidates without a solve, and `arrives`
    says whether the guess gets to the goal within the horizon at the vehicle's speed."""

    x: np.ndarray
    u: np.ndarray
    label: str
    proxy: float
    arrives: bool

    @classmethod
    def of(
        cls, problem: Problem, x: np.ndarray, u: np.ndarray, *, label: str, arrives: bool = True
    ) -> Candidate:
        proxy = float(problem.trajectory_cost(x[None], u[None])[0])
        return cls(x=x, u=u, label=label, proxy=proxy, arrives=arrives)
