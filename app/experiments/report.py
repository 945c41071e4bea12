"""The report of a sweep: the table, the fingerprint in the costs and in the states and the
throughput, as `sweep --json` writes it and `sweep` prints it."""

from __future__ import annotations

from tpfc.app.domain.methods import REFERENCE, REGISTRY
from tpfc.app.experiments.analysis import fingerprint, table
from tpfc.app.experiments.query import EVERYTHING, Query, Selection
from tpfc.app.experiments.separation import separations
from tpfc.app.experiments.store import Store, stored_name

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
    `replan` saying which of the stored episodes they are (`store.stored_name`), each method's
    throughput: its timed episodes (every one the store holds) per worker-second, and the
    fingerprint in the states (`separation`, with the slopes the theory implies)."""
    names = {stored_name(m, replan): m for m in methods}
    labels = list(names)
    reference = stored_name(REFERENCE.name, replan)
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
    claim = {m: REGISTRY[m].cost_slope if m in REGISTRY else None for m in slopes}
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
        "reference": REFERENCE.name,
        "statistic": STATISTIC,
        "table": rows,
        "slopes": slopes,
        "paper_claim_slope": claim,
        "clean": "finite, not diverged"
        + (", collision-free" if selection.collision_free else " (the nominal itself enters a solid)"),
        "throughput": throughput,
        "separation": apart,
        "theory_separation_slope": {m: REGISTRY[m].state_slope if m in REGISTRY else None for m in apart},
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
