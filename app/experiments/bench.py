"""`tpfc bench`: where the time goes, per method, measured in one run on this machine.

For each method: compiling the solver, planning the nominal, the gains, the online time per
control step of a single vehicle (one episode, as a robot would run it), and a batch of
Monte Carlo episodes on the model (or with `plant="physics"` in PyBullet) for the cost statistics
(`summary.summary`, the online solves and failed ones among them, and the median paired with
NMPC's on the same noise). `total_s` is one vehicle's whole run: plan + gains + N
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
from dataclasses import dataclass, field, replace

import numpy as np

from tpfc.app.domain.initial_guess import Guess, scenario_guess
from tpfc.app.domain.methods import REFERENCE, make_policy
from tpfc.app.domain.scenarios import Scenario
from tpfc.app.experiments.runner import run_on
from tpfc.app.experiments.statistics import Interval, paired_ratio
from tpfc.app.experiments.summary import Summary, summary, with_interval
from tpfc.app.plants import Plant
from tpfc.controllers.ilqg import CONVERGED as ILQG_CONVERGED
from tpfc.controllers.replanning import Replanning, mean_cost_gap

HEADLINE = (REFERENCE.name, "tpfc")  # the paper's Table I ratio: NMPC's total time over T-PFC's
CONVERGED = ("Solve_Succeeded", *ILQG_CONVERGED)  # an optimum: Ipopt's tolerance met, or iLQG's stop


@dataclass(frozen=True, kw_only=True)
class Timing:
    """Where one method's time went (seconds; the module docstring defines each)."""

    total_s: float
    build_s: float
    plan_s: float
    gain_s: float
    online_per_step_s: float
    feedback_per_step_s: float
    online_per_step_replans_s: float
    mc_s: float
    replan_mean_s: float | None
    replan_iterations_mean: float | None
    replan_cost_gap: float | None = None  # mean relative gap of a replan to a cold, tight re-solve


@dataclass(frozen=True, kw_only=True)
class AgainstReference:
    """A method against NMPC: the paired ratio of medians and NMPC's online time per step over
    the method's, on episode 0 and with the batch's solves averaged in."""

    median_ratio: float
    median_ratio_ci: Interval
    nmpc_over_online: float
    nmpc_over_online_replans: float


@dataclass(frozen=True, kw_only=True)
class BenchRow:
    """One method of a `bench`: its times, its nominal, the statistics of its batch and, for a
    method other than NMPC, how it compares."""

    timing: Timing
    nominal_cost: float
    status: str
    iterations: int
    summary: Summary
    costs: np.ndarray = field(repr=False, compare=False)  # per episode, for the pairing with NMPC
    against: AgainstReference | None = None

    @property
    def converged(self) -> bool:
        return self.status in CONVERGED

    def to_json(self) -> dict[str, object]:
        t = self.timing
        out: dict[str, object] = {
            "total_s": t.total_s,
            "build_s": t.build_s,
            "plan_s": t.plan_s,
            "gain_s": t.gain_s,
            "online_per_step_s": t.online_per_step_s,
            "feedback_per_step_s": t.feedback_per_step_s,
            "online_per_step_replans_s": t.online_per_step_replans_s,
            "mc_s": t.mc_s,
            "replan_mean_s": t.replan_mean_s,
            "replan_cost_gap": t.replan_cost_gap,
            "replan_iterations_mean": t.replan_iterations_mean,
            "nominal_cost": self.nominal_cost,
            "converged": self.converged,
            "status": self.status,
            "iterations": self.iterations,
        } | self.summary.to_json()
        if self.against is not None:
            a = self.against
            out |= {
                "median_ratio": a.median_ratio,
                "median_ratio_ci": list(a.median_ratio_ci),
                "nmpc_over_online": a.nmpc_over_online,
                "nmpc_over_online_replans": a.nmpc_over_online_replans,
            }
        return out


@dataclass(frozen=True, kw_only=True)
class Setup:
    """What every method of a bench runs: its episodes, noise, seed, replanning and plant."""

    runs: int
    eps: float
    seed: int
    replan: bool
    plant: Plant


@dataclass(frozen=True, kw_only=True)
class Bench:
    """A `bench` of methods on one scenario, in one run on this machine."""

    scenario: str
    setup: Setup
    guess_s: float
    methods: dict[str, BenchRow]

    @property
    def headline(self) -> tuple[BenchRow, BenchRow] | None:
        """NMPC's row and T-PFC's, when both ran: the paper's Table I ratios."""
        slow, fast = HEADLINE
        if slow in self.methods and fast in self.methods:
            return self.methods[slow], self.methods[fast]
        return None

    def to_json(self) -> dict[str, object]:
        """The `bench` JSON (docs/commands.md)."""
        out: dict[str, object] = {
            "scenario": self.scenario,
            "eps": self.setup.eps,
            "runs": self.setup.runs,
            "seed": self.setup.seed,
            "replan": self.setup.replan,
            "plant": self.setup.plant,
            "guess_s": self.guess_s,
            "methods": {m: r.to_json() for m, r in self.methods.items()},
        }
        if self.headline is not None:
            nmpc, tpfc = self.headline
            out["nmpc_over_tpfc_total"] = nmpc.timing.total_s / tpfc.timing.total_s
            if tpfc.against is not None:
                out["nmpc_over_tpfc_online"] = tpfc.against.nmpc_over_online
                out["nmpc_over_tpfc_online_replans"] = tpfc.against.nmpc_over_online_replans
        return out


def _time(sc: Scenario, method: str, guess: Guess, setup: Setup) -> BenchRow:
    """One method's row: compile, plan, one vehicle's episode 0, then the batch."""
    pb = sc.problem
    start = time.perf_counter()
    runs, plant, eps, seed = setup.runs, setup.plant, setup.eps, setup.seed
    policy = make_policy(sc, method, guess, replan=setup.replan)
    policy.build()  # compile now, so that plan_s is the solve alone
    build_s = time.perf_counter() - start
    policy.plan(pb.x0)
    if isinstance(policy, Replanning):
        policy.recording = True  # the batch's replans, for their cost gap
    single = run_on(sc, policy, [0], plant=plant, eps=eps, seed=seed)
    feedback_s = (single.online_s - policy.stats().replan_time_s) / pb.N
    start = time.perf_counter()
    batch = run_on(sc, policy, range(runs), plant=plant, eps=eps, seed=seed)
    mc_s = time.perf_counter() - start
    stats, nominal = policy.stats(), policy.nominal
    timing = Timing(
        total_s=stats.plan_time_s + stats.gain_time_s + single.online_s,
        build_s=build_s,
        plan_s=stats.plan_time_s,
        gain_s=stats.gain_time_s,
        online_per_step_s=single.online_s / pb.N,
        feedback_per_step_s=feedback_s,
        online_per_step_replans_s=feedback_s + stats.replan_time_s / (runs * pb.N),
        mc_s=mc_s,
        replan_mean_s=stats.replan_mean_s,
        replan_iterations_mean=int(stats.iterations.sum()) / stats.solves if stats.solves else None,
        replan_cost_gap=mean_cost_gap(policy) if isinstance(policy, Replanning) else None,
    )
    return BenchRow(
        timing=timing,
        nominal_cost=nominal.cost,
        status=nominal.status,
        iterations=nominal.iterations,
        summary=summary(batch),
        costs=batch.cost,
    )


def _against(row: BenchRow, reference: BenchRow) -> AgainstReference:
    ratio, ci = paired_ratio(row.costs, reference.costs)
    mine, theirs = row.timing, reference.timing
    return AgainstReference(
        median_ratio=ratio,
        median_ratio_ci=ci,
        nmpc_over_online=theirs.online_per_step_s / mine.online_per_step_s,
        nmpc_over_online_replans=theirs.online_per_step_replans_s / mine.online_per_step_replans_s,
    )


def bench(
    sc: Scenario,
    methods: list[str],
    *,
    runs: int,
    eps: float,
    seed: int,
    replan: bool = True,
    plant: Plant = "model",
) -> Bench:
    """Time each method on `sc` and print the table."""
    guess = scenario_guess(sc)
    setup = Setup(runs=runs, eps=eps, seed=seed, replan=replan, plant=plant)
    rows = {m: _time(sc, m, guess, setup) for m in methods}
    if REFERENCE.name in rows:
        reference = rows[REFERENCE.name]
        rows = {
            m: r if m == REFERENCE.name else replace(r, against=_against(r, reference))
            for m, r in rows.items()
        }
    out = Bench(scenario=sc.name, setup=setup, guess_s=guess.time_s, methods=rows)
    print_bench(out)
    return out


def print_bench(out: Bench) -> None:
    """The table of a `bench` result: times, the median cost with its 95 % bootstrap interval, and
    the paired ratio of medians to NMPC's with its interval."""
    print(
        f"{out.scenario}: ε = {out.setup.eps}, {out.setup.runs} {out.setup.plant} episodes, "
        f"{'replanning' if out.setup.replan else 'no replanning'}, guess {out.guess_s:.2f} s"
    )
    print(
        f"{'method':12s} {'total s':>8s} {'build s':>8s} {'plan s':>8s} {'gains ms':>9s} "
        f"{'online ms/step':>15s} {'+replans ms/step':>17s} {'MC s':>7s} {'nominal':>11s} {'conv':>5s} "
        f"{'median cost [95% CI]':>34s} {'/ nmpc median [95% CI]':>30s} {'replans':>8s} {'solves':>8s}"
    )
    for method, r in out.methods.items():
        t, s, a = r.timing, r.summary, r.against
        ratio = with_interval(a.median_ratio, a.median_ratio_ci) if a is not None else ""
        print(
            f"{method:12s} {t.total_s:8.3f} {t.build_s:8.3f} {t.plan_s:8.3f} "
            f"{t.gain_s * 1e3:9.2f} {t.online_per_step_s * 1e3:15.4f} "
            f"{t.online_per_step_replans_s * 1e3:17.4f} {t.mc_s:7.2f} "
            f"{r.nominal_cost:11.6g} {'yes' if r.converged else 'NO':>5s} "
            f"{with_interval(s.cost_median, s.cost_median_ci):>34s} {ratio:>30s} {s.replans_mean:8.2f} "
            f"{s.online_solves_mean:8.2f}"
        )
    for method, r in out.methods.items():
        if (note := r.summary.failure_note()) is not None:
            print(f"warning: {method}: {note}")
    if out.headline is not None:
        nmpc, tpfc = out.headline
        print(f"NMPC / T-PFC total time: {nmpc.timing.total_s / tpfc.timing.total_s:.1f}x")
    for method, r in out.methods.items():
        if r.against is not None:
            print(
                f"NMPC / {method} online time per step: {r.against.nmpc_over_online:.3g}x on episode 0, "
                f"{r.against.nmpc_over_online_replans:.3g}x with the batch's replans averaged in"
            )
        if (gap := r.timing.replan_cost_gap) is not None:
            print(f"{method}: a replan's cost within {gap:.2g} (mean, relative) of a cold, tight re-solve")
