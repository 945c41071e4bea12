"""A sweep's numerical floor: how close to the optimum its solves get, which its smallest gaps meet.

Every cost a fingerprint compares comes from solves that stop at a tolerance, so a gap between two
methods only a few times the solves' own error says nothing about its order in ε. The sweep
measures that error once, before its episodes: the nominal solved at the sweep's tolerance and
again at a thousandth of it from the same guess, |J(tol) − J(tol / 1000)|, noted in the store (at a
tolerance already tight the thousandth may be out of the solver's reach: then a hundredth, a
tenth — `TIGHTER` — and the tolerance it reached is noted with it). Where the store also holds
episodes at ε = 0, where there is no noise and every difference between two methods is numerical,
the median |J_method − J_NMPC| there is a floor too. A report
flags every ε at which a method's gap — the mean paired one, the median per-episode one — is within
`FACTOR` times the larger of the two: a slope fitted through such points measures the solver.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace

import numpy as np

from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.scenarios import Scenario
from tpfc.app.experiments.analysis import paired
from tpfc.app.experiments.query import Query
from tpfc.app.experiments.store import Store
from tpfc.controllers.planner import TOL, Planner, PlanningError

TIGHTER = (1000.0, 100.0, 10.0)  # the re-solve's tolerance: the sweep's divided by the first that solves
FACTOR = 10.0  # a gap within this many floors is flagged


@dataclass(frozen=True, kw_only=True)
class Floor:
    """The nominal's cost at the sweep's tolerance and at a tighter one (None: that solve failed,
    with its status), and per method the median |J − J_NMPC| at ε = 0 where the store has it."""

    tol: float
    tight_tol: float
    cost: float
    tight_cost: float | None
    tight_status: str
    zero_noise: dict[str, float]

    @property
    def resolve(self) -> float:
        """|J(tol) − J(tight tol)|; NaN when the tight solve failed."""
        return float("nan") if self.tight_cost is None else abs(self.cost - self.tight_cost)

    def of(self, method: str) -> float:
        """The floor a method's gaps are read against: the larger of the two measures it has."""
        values = [v for v in (self.resolve, self.zero_noise.get(method, np.nan)) if np.isfinite(v)]
        return max(values) if values else float("nan")

    def within(self, method: str, gaps: np.ndarray) -> list[bool]:
        """Per ε, whether the gap is within `FACTOR` floors (False where there is no floor)."""
        floor = self.of(method)
        return [bool(np.isfinite(floor) and g <= FACTOR * floor) for g in np.asarray(gaps, dtype=float)]

    def to_json(self) -> dict[str, object]:
        return asdict(self) | {"resolve": self.resolve, "factor": FACTOR}


def _key(scenario: str) -> str:
    return f"floor:{scenario}"


def measure_floor(store: Store, sc: Scenario) -> None:
    """Solve the scenario's nominal at its tolerance and at that divided by `TIGHTER`, once per
    store (a store holds one tolerance), and note the two costs (None for the tighter one, and the
    last status, when no tighter solve succeeded)."""
    if store.noted(_key(sc.name)) is not None:
        return
    tol = sc.spec.solver.tol or TOL
    guess = scenario_guess(sc)
    start = (guess.x, guess.u)
    cost = Planner(sc.problem, sc.spec.solver.name, tol=tol).solve(sc.problem.x0, guess=start).cost
    tight_tol, tight_cost, status = tol, None, ""
    for divisor in TIGHTER:
        tight_tol = float(f"{tol / divisor:.12g}")
        try:
            tight = Planner(sc.problem, sc.spec.solver.name, tol=tight_tol).solve(sc.problem.x0, guess=start)
        except PlanningError as err:
            status = err.status
            continue
        tight_cost, status = tight.cost, tight.status
        break
    noted = {"tol": tol, "tight_tol": tight_tol, "cost": cost, "tight_cost": tight_cost}
    store.note(_key(sc.name), json.dumps(noted | {"tight_status": status}))


def stored_floor(q: Query) -> Floor | None:
    """The floor noted for the query's scenario, with the ε = 0 gaps of its methods (store names)
    on the selected seed and runs; None for a store whose sweep did not measure one."""
    text = q.store.noted(_key(q.scenario))
    if text is None:
        return None
    zero = replace(q.selection, eps=[0.0])
    data = {m: zero.read(q.store, q.scenario, m).get(0.0) for m in q.methods}
    ref, zero_noise = data.get(q.reference), {}
    for m, o in data.items():
        if m != q.reference and o is not None and ref is not None:
            mine, theirs, _ = paired(o, ref)
            if mine.size:
                zero_noise[m] = float(np.median(np.abs(mine - theirs)))
    return Floor(**json.loads(text), zero_noise=zero_noise)
