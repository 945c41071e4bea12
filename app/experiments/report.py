"""The report of a sweep: the table, the fingerprint in the costs (the mean paired gap, and the
gap per episode) and in the states, the throughput and the numerical floor, as `sweep --json`
writes it and `sweep` prints it.

The theory's order of the per-episode gap is one above the states' separation: a control that
differs from NMPC's by Δu changes the cost of an episode by ∂J/∂u · Δu, and ∂J/∂u, zero on the
optimal nominal, is O(ε) on a noisy episode — ε · ε² for T-PFC, ε · ε for a law whose gains are
wrong at first order."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tpfc.app.domain.methods import REFERENCE, REGISTRY
from tpfc.app.experiments.analysis import (
    EpisodeGaps,
    Row,
    episode_gaps,
    fingerprint,
    reference_failures,
    table,
)
from tpfc.app.experiments.floor import FACTOR, Floor, stored_floor
from tpfc.app.experiments.query import EVERYTHING, Query, Selection
from tpfc.app.experiments.separation import Separation, separations
from tpfc.app.experiments.statistics import Slope
from tpfc.app.experiments.store import Store, stored_name
from tpfc.app.experiments.summary import with_interval

STATISTIC = (
    "per method and ε: median cost with its 95 % percentile-bootstrap interval (a diverged episode "
    "ranks worst), finite-only and 10 % trimmed means with the episodes they leave out, rates with "
    "Wilson 95 % intervals, and the ratio of medians to NMPC's on the paired episodes with its paired "
    "bootstrap interval; slopes: least-squares log-log slope of |mean paired J − J_NMPC| over the "
    "episodes every method kept finite and collision-free, with a 95 % bootstrap interval over "
    "episodes, resampled jointly across ε and methods; with antithetic noise an episode counts only "
    "with its mirror and every bootstrap resamples the pairs (the rates' Wilson intervals treat "
    "episodes as independent); throughput: episodes per worker-second of the selected units; "
    "separation: per ε the median over paired episodes of max_t ‖x_t − x_t^NMPC‖_∞ (a diverged "
    "episode ranks worst) with its bootstrap interval, the log-log slope of those medians with a "
    "bootstrap interval resampling episodes jointly across ε, and the 90th percentile over the median; "
    "episode gap slopes: the log-log slope of the median over paired episodes of |J − J_NMPC| (a lost "
    "episode ranks worst) with a bootstrap interval resampling episodes jointly across ε; both cost "
    "fingerprints leave out the episodes where NMPC failed a solve; online solves: NLP solves per "
    "episode, a failure being any status but success, its rate over solves with a Wilson 95 % "
    "interval; floor: |J(tol) − J(tol/1000)| of the nominal (tol/100 or /10 where /1000 fails) and, "
    "where stored, the median gap at "
    "ε = 0, an ε flagged when its gap is within 10 times the larger"
)


@dataclass(frozen=True, kw_only=True)
class Throughput:
    """A method's timed episodes (every one the store holds in the selected units) per worker-second."""

    episodes: int
    worker_s: float

    @property
    def episodes_per_s(self) -> float:
        return self.episodes / self.worker_s


@dataclass(frozen=True, kw_only=True)
class Report:
    """What a sweep's store says, under the methods' own names (`STATISTIC` says what each number is)."""

    scenario: str
    replan: bool  # which of the stored episodes these are (`store.stored_name`)
    noise: str
    plant: str
    tol: float  # every solve's tolerance
    reference: str
    table: list[Row]
    slopes: dict[str, Slope]  # the fingerprint in the costs: the mean paired gap
    reference_failed: np.ndarray  # per ε of the slopes: the reference's episodes left out
    episode_gaps: dict[str, EpisodeGaps]  # … and the gap per episode
    clean: str  # the rule for the fingerprint's episodes
    throughput: dict[str, Throughput]
    separation: dict[str, Separation]  # the fingerprint in the states
    floor: Floor | None  # None: the sweep measured none (no NMPC, or a store from before floors)

    @property
    def paper_claim_slope(self) -> dict[str, float | None]:
        """Each fitted method's cost slope as the paper claims it."""
        return {m: REGISTRY[m].cost_slope if m in REGISTRY else None for m in self.slopes}

    @property
    def theory_separation_slope(self) -> dict[str, float | None]:
        """Each separated method's state slope as the theory implies it."""
        return {m: REGISTRY[m].state_slope if m in REGISTRY else None for m in self.separation}

    @property
    def theory_episode_gap_slope(self) -> dict[str, float | None]:
        """Each method's per-episode gap slope as the theory implies it (module docstring)."""
        theory = {m: REGISTRY[m].state_slope if m in REGISTRY else None for m in self.episode_gaps}
        return {m: None if s is None else s + 1 for m, s in theory.items()}

    def within_floor(self, method: str, gaps: np.ndarray) -> list[bool]:
        """Per ε, whether a gap of the method is within the floor's reach (none without a floor)."""
        return [False] * len(gaps) if self.floor is None else self.floor.within(method, gaps)

    def to_json(self) -> dict[str, object]:
        """The `sweep --json` payload (less the sweep's own arguments, which the command adds)."""
        return {
            "scenario": self.scenario,
            "replan": self.replan,
            "noise": self.noise,
            "plant": self.plant,
            "tol": self.tol,
            "reference": self.reference,
            "statistic": STATISTIC,
            "table": [r.to_json() for r in self.table],
            "slopes": {
                m: {
                    "slope": fit.slope,
                    "ci": list(fit.ci),
                    "eps": fit.eps,
                    "gap": fit.gap,
                    "clean_episodes": fit.clean.astype(int),
                    "within_floor": self.within_floor(m, fit.gap),
                }
                for m, fit in self.slopes.items()
            },
            "paper_claim_slope": self.paper_claim_slope,
            "reference_failed_episodes": self.reference_failed,
            "episode_gap_slopes": {
                m: {
                    "slope": g.slope,
                    "ci": list(g.ci),
                    "eps": g.eps,
                    "median_abs_gap": g.median_abs_gap,
                    "median_abs_gap_ci": g.median_ci,
                    "episodes": g.episodes,
                    "reference_failed_excluded": g.reference_failed,
                    "within_floor": self.within_floor(m, g.median_abs_gap),
                }
                for m, g in self.episode_gaps.items()
            },
            "theory_episode_gap_slope": self.theory_episode_gap_slope,
            "clean": self.clean,
            "throughput": {
                m: {"episodes": t.episodes, "worker_s": t.worker_s, "episodes_per_s": t.episodes_per_s}
                for m, t in self.throughput.items()
            },
            "separation": {
                m: {
                    "slope": sep.slope,
                    "ci": list(sep.ci),
                    "eps": sep.eps,
                    "median": sep.median,
                    "median_ci": sep.median_ci,
                    "spread": sep.spread,
                    "episodes": sep.episodes,
                }
                for m, sep in self.separation.items()
            },
            "theory_separation_slope": self.theory_separation_slope,
            "floor": None if self.floor is None else self.floor.to_json(),
        }


def report(
    store: Store,
    scenario: str,
    methods: list[str],
    *,
    replan: bool = True,
    selection: Selection = EVERYTHING,
) -> Report:
    """The report of a sweep: the table and the slopes under the methods' own names, with
    `replan` saying which of the stored episodes they are (`store.stored_name`), each method's
    throughput: its timed episodes (every one the store holds) per worker-second, and the
    fingerprint in the states (`separation`, with the slopes the theory implies)."""
    names = {stored_name(m, replan): m for m in methods}
    labels = list(names)
    q = Query(store, scenario, labels, reference=stored_name(REFERENCE.name, replan), selection=selection)
    throughput = {}
    for label in labels:
        n, seconds = selection.timed(store, scenario, label)
        if n and seconds > 0:
            throughput[names[label]] = Throughput(episodes=n, worker_s=seconds)
    floor = stored_floor(q)
    if floor is not None:
        floor = replace(floor, zero_noise={names[m]: v for m, v in floor.zero_noise.items()})
    return Report(
        scenario=scenario,
        replan=replan,
        noise=store.noise(),
        plant=store.plant(),
        tol=float(store.setting("tol")),
        reference=REFERENCE.name,
        table=[replace(r, method=names[r.method]) for r in table(q)],
        slopes={names[label]: fit for label, fit in fingerprint(q).items()},
        reference_failed=reference_failures(q),
        episode_gaps={names[label]: g for label, g in episode_gaps(q).items()},
        clean="finite, not diverged"
        + (", collision-free" if selection.collision_free else " (the nominal itself enters a solid)"),
        throughput=throughput,
        separation={names[label]: sep for label, sep in separations(q).items()},
        floor=floor,
    )


def print_report(rep: Report) -> None:
    """The table and slopes of a `report`, one line per method and ε."""
    print(
        f"{'method':12s} {'eps':>6s} {'runs':>5s} {'median cost [95% CI]':>36s} "
        f"{'/ nmpc median [95% CI]':>26s} {'trim. mean (excl.)':>20s} "
        f"{'collision [95% CI]':>20s} {'goal [95% CI]':>20s} {'diverged':>8s} {'replans':>8s} "
        f"{'solves':>8s}"
    )
    for r in rep.table:
        s = r.summary
        ratio = with_interval(r.ratio.value, r.ratio.ci, ".4f") if r.ratio is not None else ""
        print(
            f"{r.method:12s} {r.eps:6.3f} {s.runs:5d} "
            f"{with_interval(s.cost_median, s.cost_median_ci):>36s} {ratio:>26s} "
            f"{s.cost_trimmed_mean:12.6g} ({s.cost_trimmed_excluded:3d}) "
            f"{with_interval(s.collision_rate, s.collision_rate_ci, '.2f'):>20s} "
            f"{with_interval(s.goal_rate, s.goal_rate_ci, '.2f'):>20s} "
            f"{s.diverged_rate:8.3f} {s.replans_mean:8.2f} {s.online_solves_mean:8.2f}"
        )
    for r in rep.table:
        if (note := r.summary.failure_note()) is not None:
            print(f"warning: {r.method} at ε = {r.eps:g}: {note}")
    for method, t in rep.throughput.items():
        print(f"{method}: {t.episodes_per_s:.3g} episodes/s per worker ({t.episodes} timed episodes)")
    if rep.slopes:
        print(f"clean episodes: every method's {rep.clean}")
    claim, theory = rep.paper_claim_slope, rep.theory_separation_slope
    for method, fit in rep.slopes.items():
        clean = ", ".join(str(int(c)) for c in fit.clean)
        print(
            f"|mean paired J_{method} − J_nmpc| ~ ε^{with_interval(fit.slope, fit.ci, '.2f')} "
            f"(paper: {claim[method] or '—'}; clean episodes per ε: {clean})"
        )
    if rep.reference_failed.sum():
        counts = ", ".join(str(int(c)) for c in rep.reference_failed)
        print(f"left out of the mean gaps: the episodes where NMPC failed a solve, per ε: {counts}")
    for method, g in rep.episode_gaps.items():
        lost = f", {g.reference_failed} left out: NMPC failed a solve" if g.reference_failed else ""
        print(
            f"median per-episode |J_{method} − J_nmpc| ~ ε^{with_interval(g.slope, g.ci, '.2f')} "
            f"(theory: {rep.theory_episode_gap_slope[method] or '—'}; {g.episodes} paired episodes{lost})"
        )
    for method, sep in rep.separation.items():
        spread = ", ".join(f"{v:.3g}" for v in sep.spread)
        print(
            f"median max_t |x_{method} − x_nmpc| ~ ε^{with_interval(sep.slope, sep.ci, '.2f')} "
            f"(theory: {theory[method] or '—'}; 90th percentile / median per ε: "
            f"{spread}; {sep.episodes} paired episodes)"
        )
    if rep.floor is not None:
        _print_floor(rep, rep.floor)


def _print_floor(rep: Report, floor: Floor) -> None:
    """The floor and the ε whose gaps are within its reach."""
    zero = "".join(f"; {m} at ε = 0: {v:.3g}" for m, v in floor.zero_noise.items())
    print(
        f"numerical floor: |J(tol) − J(tighter)| of the nominal = {floor.resolve:.3g} at tol {floor.tol:g}, "
        f"tighter {floor.tight_tol:g} ({floor.tight_status}){zero}"
    )
    fits = [(m, f.eps, f.gap, "mean") for m, f in rep.slopes.items()]
    fits += [(m, g.eps, g.median_abs_gap, "per-episode") for m, g in rep.episode_gaps.items()]
    for method, eps, gaps, kind in fits:
        flagged = [f"{e:g}" for e, near in zip(eps, rep.within_floor(method, gaps), strict=True) if near]
        if flagged:
            print(f"{method}: {kind} gap within {FACTOR:g}× the floor at ε = {', '.join(flagged)}")
