"""`tpfc bench`: where the time goes, per method, measured in one run on this machine.

For each method: compiling the solver, planning the nominal, the gains, the online time per
control step of a single vehicle (one episode, as a robot would run it), and a batch of
Monte Carlo episodes on the model for the cost statistics (`statistics.summary`, and the median
paired with NMPC's on the same noise). `total_s` is one vehicle's whole run: plan + gains + N
online steps (the paper's Table I measure), without the one-off compile. `nominal_cost` and
`converged` say whether the method's own nominal is the optimum, which a cost gap presumes.

One episode may well have no replan (episode 0 of car-paper at ε = 0.05 has none), so the
single vehicle's online time is also given with the batch's online solves averaged in:

    feedback_per_step_s       = (online_s(episode 0) − solve_s(episode 0)) / N
    online_per_step_replans_s = feedback_per_step_s + solve_s(batch) / (runs · N)

where solve_s is the wall time of the online solves (replans with their gains, failed ones
included; NMPC: its every step) — the expected online time per step of one vehicle. The ratios
`nmpc_over_online(_replans)` of each method (and `nmpc_over_tpfc_online(_replans)` at the top)
divide NMPC's figure by the method's.
"""

from __future__ import annotations

import time
from typing import Any

from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import REFERENCE, make_policy
from tpfc.app.domain.scenarios import Scenario
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.experiments.statistics import paired_ratio, summary
from tpfc.app.plants.model import ModelPlant
from tpfc.controllers.ilqg import CONVERGED as ILQG_CONVERGED

HEADLINE = (REFERENCE.name, "tpfc")  # the paper's Table I ratio: NMPC's total time over T-PFC's
# NMPC's online time per step over the method's: one episode's, and with the batch's solves averaged in
ONLINE_RATIOS = {
    "nmpc_over_online": "online_per_step_s",
    "nmpc_over_online_replans": "online_per_step_replans_s",
}
CONVERGED = ("Solve_Succeeded", *ILQG_CONVERGED)  # an optimum: Ipopt's tolerance met, or iLQG's stop


def bench(
    sc: Scenario, methods: list[str], runs: int, eps: float, seed: int, replan: bool = True
) -> dict[str, Any]:
    """Time each method on `sc` and print the table; the `bench` JSON (docs/commands.md)."""
    pb = sc.problem
    guess = scenario_guess(sc)
    out: dict[str, Any] = {
        "scenario": sc.name,
        "eps": eps,
        "runs": runs,
        "seed": seed,
        "replan": replan,
        "guess_s": guess.time_s,
    }
    rows: dict[str, dict[str, Any]] = {}
    costs = {}
    for method in methods:
        start = time.perf_counter()
        policy = make_policy(sc, method, guess, replan=replan)
        policy.build()  # compile now, so that plan_s is the solve alone
        build_s = time.perf_counter() - start
        policy.plan(pb.x0)
        single = run_episodes(pb, policy, ModelPlant(pb, eps, seed), [0])
        feedback_s = (single.online_s - policy.stats().replan_time_s) / pb.N
        start = time.perf_counter()
        batch = run_episodes(pb, policy, ModelPlant(pb, eps, seed), range(runs))
        mc_s = time.perf_counter() - start
        stats, nominal = policy.stats(), policy.nominal
        rows[method] = {
            "total_s": stats.plan_time_s + stats.gain_time_s + single.online_s,
            "build_s": build_s,
            "plan_s": stats.plan_time_s,
            "gain_s": stats.gain_time_s,
            "online_per_step_s": single.online_s / pb.N,
            "feedback_per_step_s": feedback_s,
            "online_per_step_replans_s": feedback_s + stats.replan_time_s / (runs * pb.N),
            "mc_s": mc_s,
            "replan_mean_s": stats.replan_mean_s,
            "replan_iterations_mean": int(stats.iterations.sum()) / stats.solves if stats.solves else None,
            "nominal_cost": nominal.cost,
            "converged": nominal.status in CONVERGED,
            "status": nominal.status,
            "iterations": nominal.iterations,
        } | summary(batch.cost, batch.collided, batch.reached, batch.diverged, batch.replans)
        costs[method] = batch.cost
    for method, row in rows.items():
        if REFERENCE.name in costs and method != REFERENCE.name:
            ratio, ci = paired_ratio(costs[method], costs[REFERENCE.name])
            row |= {"median_ratio": ratio, "median_ratio_ci": list(ci)}
            reference = rows[REFERENCE.name]
            for key, online in ONLINE_RATIOS.items():
                row[key] = reference[online] / row[online]
    out["methods"] = rows
    slow, fast = HEADLINE
    if slow in rows and fast in rows:
        out["nmpc_over_tpfc_total"] = rows[slow]["total_s"] / rows[fast]["total_s"]
        for key in ONLINE_RATIOS:
            out[key.replace("nmpc_over", "nmpc_over_tpfc")] = rows[fast][key]
    print_bench(out)
    return out


def _ci(value: float, interval: list[float]) -> str:
    lo, hi = interval
    return f"{value:.6g} [{lo:.6g}, {hi:.6g}]"


def print_bench(out: dict[str, Any]) -> None:
    """The table of a `bench` result: times, the median cost with its 95 % bootstrap interval, and
    the paired ratio of medians to NMPC's with its interval."""
    rows: dict[str, dict[str, Any]] = out["methods"]
    print(
        f"{out['scenario']}: ε = {out['eps']}, {out['runs']} model episodes, "
        f"{'replanning' if out['replan'] else 'no replanning'}, guess {out['guess_s']:.2f} s"
    )
    print(
        f"{'method':12s} {'total s':>8s} {'build s':>8s} {'plan s':>8s} {'gains ms':>9s} "
        f"{'online ms/step':>15s} {'+replans ms/step':>17s} {'MC s':>7s} {'nominal':>11s} {'conv':>5s} "
        f"{'median cost [95% CI]':>34s} {'/ nmpc median [95% CI]':>30s} {'replans':>8s}"
    )
    for method, r in rows.items():
        ratio = _ci(r["median_ratio"], r["median_ratio_ci"]) if "median_ratio" in r else ""
        print(
            f"{method:12s} {r['total_s']:8.3f} {r['build_s']:8.3f} {r['plan_s']:8.3f} "
            f"{r['gain_s'] * 1e3:9.2f} {r['online_per_step_s'] * 1e3:15.4f} "
            f"{r['online_per_step_replans_s'] * 1e3:17.4f} {r['mc_s']:7.2f} "
            f"{r['nominal_cost']:11.6g} {'yes' if r['converged'] else 'NO':>5s} "
            f"{_ci(r['cost_median'], r['cost_median_ci']):>34s} {ratio:>30s} {r['replans_mean']:8.2f}"
        )
    if "nmpc_over_tpfc_total" in out:
        print(f"NMPC / T-PFC total time: {out['nmpc_over_tpfc_total']:.1f}x")
    for method, r in rows.items():
        if "nmpc_over_online" in r:
            print(
                f"NMPC / {method} online time per step: {r['nmpc_over_online']:.3g}x on episode 0, "
                f"{r['nmpc_over_online_replans']:.3g}x with the batch's replans averaged in"
            )
