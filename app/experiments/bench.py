"""`tpfc bench`: where the time goes, per method, measured in one run on this machine.

For each method: compiling the solver, planning the nominal, the gains, the online time per
control step of a single vehicle (one episode, as a robot would run it), and a batch of
Monte Carlo episodes on the model for the mean cost. `total_s` is one vehicle's whole run:
plan + gains + N online steps (the paper's Table I measure), without the one-off compile.
"""

from __future__ import annotations

import time

import numpy as np

from tpfc.app.experiments.model_plant import ModelPlant
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.guessing import scenario_guess
from tpfc.app.methods import make_policy
from tpfc.app.scenarios import Scenario

HEADLINE = ("nmpc", "tpfc")  # the paper's Table I ratio: NMPC's total time over T-PFC's


def bench(sc: Scenario, methods: list[str], runs: int, eps: float, seed: int) -> dict[str, object]:
    """Time each method on `sc` and print the table; the `bench` JSON of DESIGN.md."""
    pb = sc.problem
    guess = scenario_guess(sc)
    out: dict[str, object] = {"scenario": sc.name, "eps": eps, "runs": runs, "guess_s": guess.time_s}
    rows: dict[str, dict[str, float]] = {}
    for method in methods:
        start = time.perf_counter()
        policy = make_policy(sc, method, guess)
        policy.build()  # compile now, so that plan_s is the solve alone
        build_s = time.perf_counter() - start
        policy.plan(pb.x0)
        single = run_episodes(pb, policy, ModelPlant(pb, eps, seed), [0])
        online = single.online_s / pb.N
        start = time.perf_counter()
        batch = run_episodes(pb, policy, ModelPlant(pb, eps, seed), range(runs))
        mc_s = time.perf_counter() - start
        stats = policy.stats()
        rows[method] = {
            "total_s": stats.plan_time_s + stats.gain_time_s + single.online_s,
            "build_s": build_s,
            "plan_s": stats.plan_time_s,
            "gain_s": stats.gain_time_s,
            "online_per_step_s": online,
            "mc_s": mc_s,
            "cost_mean": float(np.nanmean(batch.cost)),
            "replans_mean": float(batch.replans.mean()),
        }
    out["methods"] = rows
    print(f"{sc.name}: ε = {eps}, {runs} model episodes, N = {pb.N}, guess {guess.time_s:.2f} s")
    print(
        f"{'method':12s} {'total s':>8s} {'build s':>8s} {'plan s':>8s} {'gains ms':>9s} "
        f"{'online ms/step':>15s} {f'{runs} eps s':>9s} {'cost mean':>11s} {'replans':>8s}"
    )
    for method, r in rows.items():
        print(
            f"{method:12s} {r['total_s']:8.3f} {r['build_s']:8.3f} {r['plan_s']:8.3f} "
            f"{r['gain_s'] * 1e3:9.2f} {r['online_per_step_s'] * 1e3:15.4f} {r['mc_s']:9.2f} "
            f"{r['cost_mean']:11.6g} {r['replans_mean']:8.2f}"
        )
    slow, fast = HEADLINE
    if slow in rows and fast in rows:
        ratio = rows[slow]["total_s"] / rows[fast]["total_s"]
        out["nmpc_over_tpfc_total"] = ratio
        print(f"NMPC / T-PFC total time: {ratio:.1f}x")
    return out
