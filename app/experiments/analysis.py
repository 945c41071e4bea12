"""What a sweep's store says: the table of robust statistics and the theory's fingerprint.

The table gives, per method and ε, the statistics of `statistics.summary` over every stored
episode (the lost ones ranking worst) and, against the reference (NMPC), the ratio of medians on
the paired episodes with its paired bootstrap interval.

The fingerprint is the paper's claim made measurable: |J_method − J_NMPC| = O(ε³) for T-PFC and
O(ε²) for T-LQR and iLQG. The statistic is the **mean paired difference over the clean
episodes**: at each ε, the mean over episodes k of J_method,k − J_NMPC,k, where episode k is the
same noise stream for every method and every ε, and k counts only if *every* method of the sweep
kept it finite, collision-free and not diverged at that ε. Why this statistic:

* the theory is an expansion of the expected cost about the nominal, so it speaks of a mean;
* an episode that slid into a barrier or a steering limit (costs of 10¹⁷ and more) lies outside
  the small-noise regime the expansion describes, and one such episode would set the mean alone:
  leaving it out is what keeps the mean defined and finite;
* the exclusion is paired — the same episodes for every method — so it never favours one
  method's gap over another's, and how many episodes remain at each ε is reported with it.

The slope is the least-squares slope of log |gap| against log ε over the grid's ε > 0; its
interval is a percentile bootstrap that resamples the noise streams jointly for all ε and all
methods (`statistics.gap_slopes`), so it carries the correlation across ε and is paired.

A store of antithetic episodes (`model_plant`; the sweep's default) is read in pairs: an episode
is clean only with its mirror, and every bootstrap — the medians', the ratios', the slopes' —
resamples pairs, since the two episodes of a pair are not independent. A `Selection` restricts
what is read to the sweep that was asked for (its ε grid, seed and runs), whatever else the
store holds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tpfc.app.experiments.model_plant import pair_of
from tpfc.app.experiments.statistics import Slope, gap_slopes, paired_ratio, summary
from tpfc.app.experiments.store import Outcomes, Store

REFERENCE = "nmpc"
PAPER_SLOPE = {"tpfc": 3.0, "tpfc-active": 3.0, "tlqr": 2.0, "ilqg": 2.0}  # O(ε³) against O(ε²)


@dataclass(frozen=True)
class Selection:
    """Which stored episodes a report reads: its ε grid, seed and first `runs` episodes (None: all);
    and whether the fingerprint's clean episodes must be collision-free — not when the nominal
    itself enters a solid (`trailers-paper` grazes its ellipse), where every noisy episode does and
    a collision says nothing about leaving the small-noise regime."""

    eps: Sequence[float] | None = None
    seed: int | None = None
    runs: int | None = None
    collision_free: bool = True

    def read(self, store: Store, scenario: str, method: str) -> dict[float, Outcomes]:
        """The selected episodes of one method, per ε."""
        out = {}
        for eps, o in store.outcomes(scenario, method).items():
            if not self._eps_in(eps):
                continue
            seeds, episodes = (np.array(v) for v in zip(*o.keys, strict=True))
            keep = np.ones(len(o.keys), dtype=bool)
            if self.seed is not None:
                keep &= seeds == self.seed
            if self.runs is not None:
                keep &= episodes < self.runs
            if keep.any():
                out[eps] = o.take(keep)
        return out

    def timed(self, store: Store, scenario: str, method: str) -> tuple[int, float]:
        """Episodes of one method in the selected units of work, and the worker-seconds they took."""
        n, seconds = 0, 0.0
        for eps, seed, first, episodes, s in store.units(scenario, method):
            seeded = self.seed is None or seed == self.seed
            if self._eps_in(eps) and seeded and (self.runs is None or first < self.runs):
                n, seconds = n + episodes, seconds + s
        return n, seconds

    def _eps_in(self, eps: float) -> bool:
        return self.eps is None or bool(np.isclose(self.eps, eps, rtol=0, atol=1e-12).any())


EVERYTHING = Selection()


@dataclass(frozen=True)
class Query:
    """What a report reads: a scenario's methods in a store, the reference they are measured
    against and which of their episodes (`Selection`)."""

    store: Store
    scenario: str
    methods: list[str]
    reference: str = REFERENCE
    selection: Selection = EVERYTHING

    def read(self, method: str) -> dict[float, Outcomes]:
        """The selected episodes of one method, per ε."""
        return self.selection.read(self.store, self.scenario, method)

    def shared_grid(self) -> tuple[dict[str, dict[float, Outcomes]], list[float]]:
        """Each method's selected episodes per ε and the ε > 0 every method has (a fingerprint's
        grid); no grid when the reference is not among the methods."""
        if self.reference not in self.methods:
            return {}, []
        data = {m: self.read(m) for m in self.methods}
        return data, sorted(e for e in set.intersection(*(set(d) for d in data.values())) if e > 0)


def groups(store: Store, keys: list[tuple[int, int]]) -> np.ndarray | None:
    """The bootstrap's group of each (seed, episode): its antithetic pair in an antithetic store,
    None (every episode its own) otherwise."""
    if store.noise() != "antithetic":
        return None
    label: dict[tuple[int, int], int] = {}
    return np.array([label.setdefault((s, pair_of(e)), len(label)) for s, e in keys], dtype=int)


def _paired(a: Outcomes, b: Outcomes) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """The costs of the episodes (seed, episode) both have, in one order, and their keys."""
    where = {k: i for i, k in enumerate(b.keys)}
    ia = np.array([i for i, k in enumerate(a.keys) if k in where], dtype=int)
    ib = np.array([where[a.keys[i]] for i in ia], dtype=int)
    return a.cost[ia], b.cost[ib], [a.keys[i] for i in ia]


def table(q: Query) -> list[dict]:
    """Per (method, ε) in stored order: the `mc` statistics, and the paired ratio of medians
    against the reference when it is among the query's methods."""
    ref = q.read(q.reference) if q.reference in q.methods else {}
    rows = []
    for method in q.methods:
        for eps, o in sorted(q.read(method).items()):
            row: dict = {"method": method, "eps": eps}
            row |= summary(o.cost, o.collided, o.reached, o.diverged, o.replans, groups(q.store, o.keys))
            if method != q.reference and eps in ref:
                mine, theirs, keys = _paired(o, ref[eps])
                if mine.size:
                    ratio, ci = paired_ratio(mine, theirs, groups=groups(q.store, keys))
                    row |= {"median_ratio": ratio, "median_ratio_ci": list(ci), "paired_runs": int(mine.size)}
            rows.append(row)
    return rows


def fingerprint(q: Query) -> dict[str, Slope]:
    """Per method other than the reference, the slope of |mean paired J − J_ref| on the clean
    episodes against ε (module docstring); {} when the reference is not among the methods."""
    data, grid = q.shared_grid()
    if not grid:
        return {}
    streams = sorted({k for d in data.values() for e in grid for k in d[e].keys})
    if q.store.noise() == "antithetic":  # a mirror stored for no method is a lost episode of its pair
        streams = sorted(set(streams) | {(s, e ^ 1) for s, e in streams})
    column = {k: j for j, k in enumerate(streams)}
    shape = (len(grid), len(streams))
    clean = np.ones(shape, dtype=bool)
    costs = {}
    for method, by_eps in data.items():
        cost, kept = np.full(shape, np.nan), np.zeros(shape, dtype=bool)
        for i, eps in enumerate(grid):
            o = by_eps[eps]
            cols = [column[k] for k in o.keys]
            cost[i, cols] = o.cost
            kept[i, cols] = np.isfinite(o.cost) & ~o.diverged & ~(o.collided & q.selection.collision_free)
        costs[method], clean = cost, clean & kept
    with np.errstate(invalid="ignore"):
        diffs = {m: costs[m] - costs[q.reference] for m in q.methods if m != q.reference}
    return gap_slopes(grid, diffs, clean, groups=groups(q.store, streams))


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
    "bootstrap interval resampling episodes jointly across ε, and the 90th percentile over the median"
)


def report(
    store: Store, scenario: str, methods: list[str], replan: bool = True, selection: Selection = EVERYTHING
) -> dict:
    """The `sweep --json` payload: the table and the slopes under the methods' own names, with
    `replan` saying which of the stored episodes they are (`sweep.stored_name`), each method's
    throughput: its timed episodes (every one the store holds) per worker-second, and the
    fingerprint in the states (`separation`, with the slopes the theory implies)."""
    from tpfc.app.experiments.separation import THEORY_SLOPE, separations
    from tpfc.app.experiments.sweep import stored_name

    names = {stored_name(m, replan): m for m in methods}
    labels = list(names)
    reference = stored_name(REFERENCE, replan)
    q = Query(store, scenario, labels, reference, selection)
    rows = [r | {"method": names[r["method"]]} for r in table(q)]
    slopes = {
        names[label]: {
            "slope": fit.slope,
            "ci": list(fit.ci),
            "eps": fit.eps,
            "gap": fit.gap,
            "clean_episodes": fit.clean.astype(int),
        }
        for label, fit in fingerprint(q).items()
    }
    claim = {m: PAPER_SLOPE.get(m) for m in slopes}
    apart = {
        names[label]: {
            "slope": sep.slope,
            "ci": list(sep.ci),
            "eps": sep.eps,
            "median": sep.median,
            "median_ci": sep.median_ci,
            "spread": sep.spread,
            "episodes": sep.episodes,
        }
        for label, sep in separations(q).items()
    }
    throughput = {}
    for label in labels:
        n, seconds = selection.timed(store, scenario, label)
        if n and seconds > 0:
            throughput[names[label]] = {"episodes": n, "worker_s": seconds, "episodes_per_s": n / seconds}
    return {
        "scenario": scenario,
        "replan": replan,
        "noise": store.noise(),
        "reference": REFERENCE,
        "statistic": STATISTIC,
        "table": rows,
        "slopes": slopes,
        "paper_claim_slope": claim,
        "clean": "finite, not diverged"
        + (", collision-free" if selection.collision_free else " (the nominal itself enters a solid)"),
        "throughput": throughput,
        "separation": apart,
        "theory_separation_slope": {m: THEORY_SLOPE.get(m) for m in apart},
    }


def _ci(value: float, interval: list[float], fmt: str = ".6g") -> str:
    return f"{value:{fmt}} [{interval[0]:{fmt}}, {interval[1]:{fmt}}]"


def print_report(rep: dict) -> None:
    """The table and slopes of a `report`, one line per method and ε."""
    print(
        f"{'method':12s} {'eps':>6s} {'runs':>5s} {'median cost [95% CI]':>36s} "
        f"{'/ nmpc median [95% CI]':>26s} {'trim. mean (excl.)':>20s} "
        f"{'collision [95% CI]':>20s} {'goal [95% CI]':>20s} {'diverged':>8s} {'replans':>8s}"
    )
    for r in rep["table"]:
        ratio = _ci(r["median_ratio"], r["median_ratio_ci"], ".4f") if "median_ratio" in r else ""
        print(
            f"{r['method']:12s} {r['eps']:6.3f} {r['runs']:5d} "
            f"{_ci(r['cost_median'], r['cost_median_ci']):>36s} {ratio:>26s} "
            f"{r['cost_trimmed_mean']:12.6g} ({r['cost_trimmed_excluded']:3d}) "
            f"{_ci(r['collision_rate'], r['collision_rate_ci'], '.2f'):>20s} "
            f"{_ci(r['goal_rate'], r['goal_rate_ci'], '.2f'):>20s} "
            f"{r['diverged_rate']:8.3f} {r['replans_mean']:8.2f}"
        )
    for method, t in rep["throughput"].items():
        print(f"{method}: {t['episodes_per_s']:.3g} episodes/s per worker ({t['episodes']} timed episodes)")
    if rep["slopes"]:
        print(f"clean episodes: every method's {rep['clean']}")
    for method, s in rep["slopes"].items():
        clean = ", ".join(str(int(c)) for c in s["clean_episodes"])
        print(
            f"|mean paired J_{method} − J_nmpc| ~ ε^{_ci(s['slope'], s['ci'], '.2f')} "
            f"(paper: {rep['paper_claim_slope'][method] or '—'}; clean episodes per ε: {clean})"
        )
    for method, s in rep["separation"].items():
        spread = ", ".join(f"{v:.3g}" for v in s["spread"])
        print(
            f"median max_t |x_{method} − x_nmpc| ~ ε^{_ci(s['slope'], s['ci'], '.2f')} "
            f"(theory: {rep['theory_separation_slope'][method] or '—'}; 90th percentile / median per ε: "
            f"{spread}; {s['episodes']} paired episodes)"
        )
