"""What nmpc-rti's QP budget costs: its mean paired gap to NMPC with the QP capped (the default) and
solved out.

Run: python benchmarks/rti_qp_budget.py [--scenario car-paper] [--eps 0.001] [--runs 20]
     [--caps 6,50]

nmpc-rti takes one SQP step a period, its QP solved by HPIPM with at most `QP_OPTIONS["iter_max"]`
interior point iterations (`controllers.rti`): the real-time budget. A capped interior point
iterate stays short of the QP's solution, most where bounds are active, and that leaves a part of
the closed loop's cost that does not shrink with ε. Per cap this prints the mean over antithetic
episodes (seed 0, the sweep's noise) of J_rti − J_NMPC; a cap above the default also tightens the
QP's residual tolerances to 1e-10, so it is solved out.
"""

from __future__ import annotations

import argparse

import numpy as np

import tpfc.controllers.rti as rti
from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import planned_policy
from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.plants.model import ModelPlant

DEFAULT_CAP = rti.QP_OPTIONS["iter_max"]
RESIDUALS = ("res_g_max", "res_b_max", "res_d_max", "res_m_max")


def costs(scenario: str, method: str, eps: float, runs: int) -> np.ndarray:
    """Incurred costs of episodes 0 … runs − 1 (antithetic noise, seed 0), no replanning."""
    sc = load_scenario(scenario)
    policy = planned_policy(sc, method, scenario_guess(sc), replan=False)
    plant = ModelPlant(sc.problem, eps, 0, antithetic=True)
    return run_episodes(sc.problem, policy, plant, list(range(runs))).cost


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="car-paper")
    ap.add_argument("--eps", type=float, default=0.001)
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--caps", default=f"{DEFAULT_CAP},50", help="comma list of QP iteration caps")
    args = ap.parse_args()
    reference = costs(args.scenario, "nmpc", args.eps, args.runs)
    print(f"{args.scenario}, ε = {args.eps:g}, {args.runs} episodes: NMPC's mean cost {reference.mean():.6g}")
    for cap in (int(c) for c in args.caps.split(",")):
        rti.QP_OPTIONS["iter_max"] = cap
        tolerance = 1e-6 if cap <= DEFAULT_CAP else 1e-10
        rti.QP_OPTIONS.update(dict.fromkeys(RESIDUALS, tolerance))
        gap = costs(args.scenario, "nmpc-rti", args.eps, args.runs) - reference
        budget = f"QP capped at {cap} iterations (residuals {tolerance:g})"
        print(f"  {budget}: mean J_rti − J_NMPC {gap.mean():.4g}")


if __name__ == "__main__":
    main()
