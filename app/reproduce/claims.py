"""The paper's claims beside what this project measures: the Results index's claims table.

Each claim's "measured here" cell is a template whose `{EXP:PATH:FMT}` references are filled in
from the results files (`values.Reference`), and linked to the experiments they come from; its
verdict is a function of the same numbers (an interval above or below the claimed order, a ratio
beside the claimed factor), so a new measurement that no longer supports a verdict changes it.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from tpfc.app.reproduce.physics import GRID, PHYSICS_SYSTEMS, solves_ratio
from tpfc.app.reproduce.values import PathError, Reference, lookup

Results = Mapping[str, Mapping[str, Any]]  # experiment name -> its results file
NOT_MEASURED = "not measured yet"
REFERENCE = re.compile(r"\{([a-z0-9-]+:[^{}:]+:[^{}]*)\}")
SYSTEMS = {
    "quadrotor": "the quadrotor",
    "trailers-paper": "trailers-paper",
    "car-paper": "car-paper (ε ≤ 0.004)",
}


@dataclass(frozen=True)
class Claim:
    """One row: what the paper says, the measured cell's template, and the verdict's rule."""

    paper: str
    measured: str
    verdict: Callable[[Results], str | None]  # None: some number it needs is not measured

    def references(self) -> list[Reference]:
        return [Reference.parse(m) for m in REFERENCE.findall(self.measured)]

    def experiments(self) -> list[str]:
        """The experiments the cell cites, in order of first mention."""
        return list(dict.fromkeys(r.experiment for r in self.references()))


def value(results: Results, experiment: str, path: str) -> Any:
    """A number of an experiment's result, or None when it is not measured."""
    if experiment not in results:
        return None
    try:
        return lookup(results[experiment]["result"], path)
    except PathError:
        return None


def _slopes(results: Results, method: str, key: str = "slopes") -> dict[str, list[float]] | None:
    """Per paper system, the interval of `method`'s fitted slope; None if one is not measured."""
    out = {s: value(results, f"fingerprint-{s}", f"{key}.{method}.ci") for s in SYSTEMS}
    return None if any(v is None for v in out.values()) else out


def _named(systems: list[str]) -> str:
    return ", ".join(SYSTEMS[s] for s in systems)


def order_claim(results: Results) -> str | None:
    cis = _slopes(results, "tpfc-active")
    if cis is None:
        return None
    above = [s for s, (lo, _) in cis.items() if lo > 3]
    if len(above) == len(cis):
        return (
            "**confirmed** on all three systems, and stronger on the average: the mean gap is O(ε⁴), "
            "since the ε³ term is odd in the noise"
        )
    rest = [s for s in cis if s not in above]
    return (
        f"**confirmed** on {_named(above)}; not resolved on {_named(rest)}" if above else "**not confirmed**"
    )


def paper_gains_claim(results: Results) -> str | None:
    cis = _slopes(results, "tpfc")
    if cis is None:
        return None
    below = [s for s, (_, hi) in cis.items() if hi < 3]
    if not below:
        return "**confirmed** for the paper's gains"
    return (
        f"**not confirmed for the paper's gains** on {_named(below)}; the order holds for the "
        "active-set variant, the exact derivative of the constrained optimal policy"
    )


def baselines_claim(results: Results) -> str | None:
    tpfc, tlqr, ilqg = (_slopes(results, m) for m in ("tpfc-active", "tlqr", "ilqg"))
    if tpfc is None or tlqr is None or ilqg is None:
        return None
    lower = [s for s in SYSTEMS if max(tlqr[s][1], ilqg[s][1]) < tpfc[s][0]]
    if len(lower) == len(SYSTEMS):
        return (
            '**confirmed as "of lower order than T-PFC"** on all three systems; the fitted slopes mix '
            "ε² with the ε⁴ every linear law shares"
        )

    def reaching(s: str) -> str:
        names = [f"{name}'s" for name, ci in (("T-LQR", tlqr), ("iLQG", ilqg)) if ci[s][1] >= tpfc[s][0]]
        verb = "intervals reach" if len(names) > 1 else "interval reaches"
        return f"on {SYSTEMS[s]} {' and '.join(names)} {verb} T-PFC's"

    others = "; ".join(reaching(s) for s in SYSTEMS if s not in lower)
    return f'**confirmed as "of lower order than T-PFC"** on {_named(lower) or "none"}; {others}'


def episode_order_claim(results: Results) -> str | None:
    """Per episode, T-PFC's gap is of the theory's order (its interval reaches 3 or lies above) and
    each baseline's of a lower one (its interval below T-PFC's)."""
    key = "episode_gap_slopes"
    tpfc, tlqr, ilqg = (_slopes(results, m, key) for m in ("tpfc-active", "tlqr", "ilqg"))
    if tpfc is None or tlqr is None or ilqg is None:
        return None
    order = [s for s in SYSTEMS if tpfc[s][1] >= 3]
    lower = [s for s in SYSTEMS if max(tlqr[s][1], ilqg[s][1]) < tpfc[s][0]]
    if len(order) == len(lower) == len(SYSTEMS):
        return (
            "**confirmed** on all three systems: T-PFC's per-episode gap is O(ε³), T-LQR's and "
            "iLQG's of lower order"
        )
    return (
        f"T-PFC's per-episode gap O(ε³) on {_named(order) or 'none'}; T-LQR's and iLQG's of lower order "
        f"on {_named(lower) or 'none'} of the three systems"
    )


def performance_claim(results: Results) -> str | None:
    ratio = value(results, "table1-car-paper", "methods.tpfc-active.median_ratio_ci")
    if ratio is None:
        return None
    above = 100 * (ratio[1] - 1)
    if above <= 2:
        return f"**confirmed** for the active-set T-PFC: its median within {above:.1f} % of NMPC's"
    return f"**not confirmed**: the active-set T-PFC's median is up to {above:.1f} % above NMPC's"


def speed_claim(results: Results) -> str | None:
    totals = [value(results, f"table1-{s}", "nmpc_over_tpfc_total") for s in SYSTEMS]
    online = value(results, "table1-car-paper", "nmpc_over_tpfc_online_replans")
    if online is None or any(t is None for t in totals):
        return None
    if min(totals) >= 100:
        return "**confirmed** in total time"
    return (
        f"**not confirmed** at 100× in total time (at most {max(totals):.0f}×) against a warm-started "
        "primal-dual NMPC on the fastest backend; " + ("confirmed online" if online >= 100 else "nor online")
    )


def replans_claim(results: Results) -> str | None:
    rates = [value(results, "mc-car-paper", f"{m}.replans_mean") for m in ("tpfc", "tpfc-active")]
    if any(r is None for r in rates):
        return None
    if max(rates) < 1:
        return "**confirmed** on the model: fewer than one replan an episode"
    return f"**not confirmed**: up to {max(rates):.2f} replans an episode"


FEWER, HIGH_NOISE = 8.0, 0.25  # Fig. 1(b): NMPC re-solves eight times as often for ε > 0.25
TPFCS = ("tpfc", "tpfc-active")


def _times(ratio: float) -> str:
    return "∞×" if ratio == float("inf") else f"{ratio:.1f}×"


def fewer_replans_claim(results: Results) -> str | None:
    """Fig. 1(b) on physics: NMPC's mean solves per episode over each T-PFC's, at every ε > 0.25 of
    both worlds; against T-PFC's interval's upper end too, so a verdict holds beyond the sampling."""
    ratios: list[tuple[float, float, str]] = []  # (ratio, at T-PFC's upper end, where)
    for s in PHYSICS_SYSTEMS:
        for e in (e for e in GRID if e > HIGH_NOISE):
            nmpc = value(results, f"physics-{s}", f"nmpc.table[method=nmpc,eps={e:g}].online_solves_mean")
            for m in TPFCS:
                row = value(results, f"physics-{s}", f"sweep.table[method={m},eps={e:g}]")
                if nmpc is None or row is None or row["online_solves_mean"] is None:
                    return None
                mean, hi = row["online_solves_mean"], row["online_solves_mean_ci"][1]
                ratio = nmpc / mean if mean else float("inf")
                bound = nmpc / hi if hi else float("inf")
                ratios.append((ratio, bound, f"`{m}` on {s} at ε = {e:g}"))
    least, where = min((r, w) for r, _, w in ratios)
    bound, bound_where = min((b, w) for _, b, w in ratios)
    if bound >= FEWER:
        return (
            f"**confirmed** in PyBullet: at every ε > {HIGH_NOISE:g} on both worlds NMPC solves at least "
            f"{_times(bound)} as often as either T-PFC, its solves taken at the upper end of their 95 % "
            "interval"
        )
    if least >= FEWER:
        return (
            f"**confirmed on the means** (at least {_times(least)}), not beyond their intervals: "
            f"{_times(bound)} against the upper end of {bound_where}'s"
        )
    return f"**not confirmed**: NMPC solves only {_times(least)} as often as {where}"


def tlqr_claim(results: Results) -> str | None:
    ratio = value(results, "table1-car-paper", "methods.tlqr.median_ratio")
    if ratio is None:
        return None
    return f"**roughly**: {100 * (ratio - 1):.1f} % above NMPC's median, and its gap grows an order faster"


def _ratio(experiment: str, row: str) -> str:
    """A median ratio to NMPC's and its interval, as references."""
    return f"{{{experiment}:{row}.median_ratio:.3f}} {{{experiment}:{row}.median_ratio_ci:.3f}}"


def _per_system(method: str, key: str) -> str:
    return ", ".join(
        f"ε^{{fingerprint-{s}:{key}.{method}.slope:.2f}} {{fingerprint-{s}:{key}.{method}.ci:.2f}} on {name}"
        for s, name in SYSTEMS.items()
    )


def _solves_ratios() -> str:
    """NMPC's solves over each T-PFC's per world and ε > 0.25, as references."""
    high = [e for e in GRID if e > HIGH_NOISE]
    return "; ".join(
        f"{s}: "
        + ", ".join(
            f"`{m}` " + ", ".join(f"{{physics-{s}:{solves_ratio(m, e)}:.1f}}×" for e in high) for m in TPFCS
        )
        for s in PHYSICS_SYSTEMS
    )


CLAIMS = (
    Claim(
        "T-PFC's closed loop is within O(ε³) of the optimal stochastic one (Sec. III)",
        "mean gap to NMPC's closed loop (active-set gains, no replanning) "
        + _per_system("tpfc-active", "slopes")
        + "; in the states (theory: 2) "
        + _per_system("tpfc-active", "separation"),
        order_claim,
    ),
    Claim(
        "… for the T-PFC the paper builds, with its gains fed back through every control",
        "the paper's gains (`tpfc`), fed back through controls held at a bound on the nominal: "
        + _per_system("tpfc", "slopes"),
        paper_gains_claim,
    ),
    Claim(
        "T-LQR and iLQG/DDP remain O(ε²)",
        "T-LQR " + _per_system("tlqr", "slopes") + "; iLQG " + _per_system("ilqg", "slopes"),
        baselines_claim,
    ),
    Claim(
        "… episode by episode: T-PFC's error is O(ε³), a law with first-order-wrong gains O(ε²) (Sec. III)",
        "median over paired episodes of |J − J_NMPC| (no replanning): T-PFC "
        + _per_system("tpfc-active", "episode_gap_slopes")
        + "; T-LQR "
        + _per_system("tlqr", "episode_gap_slopes")
        + "; iLQG "
        + _per_system("ilqg", "episode_gap_slopes"),
        episode_order_claim,
    ),
    Claim(
        "near identical performance to NMPC up to moderate noise",
        "median cost / NMPC's at ε = 0.05 with replanning, car-paper: "
        + ", ".join(
            f"{m} {_ratio('table1-car-paper', f'methods.{m}')}" for m in ("tpfc-active", "tpfc", "tlqr")
        ),
        performance_claim,
    ),
    Claim(
        "T-PFC takes about 100× less time than NMPC (Table I, total)",
        "NMPC / T-PFC total {table1-car-paper:nmpc_over_tpfc_total:.1f}× on car-paper, "
        "{table1-trailers-paper:nmpc_over_tpfc_total:.1f}× on trailers-paper, "
        "{table1-quadrotor:nmpc_over_tpfc_total:.1f}× on the quadrotor; against NMPC warm-started with "
        "primal values only (`nmpc-primal`) "
        "{table1-car-paper:methods.nmpc-primal.total_s/methods.tpfc.total_s:.0f}× "
        "on car-paper; online per step {table1-car-paper:nmpc_over_tpfc_online:.0f}× on car-paper "
        "({table1-car-paper:nmpc_over_tpfc_online_replans:.0f}× with the replans averaged in)",
        speed_claim,
    ),
    Claim(
        "T-PFC replans rarely even at medium noise",
        "{mc-car-paper:tpfc.replans_mean:.2f} (tpfc) and {mc-car-paper:tpfc-active.replans_mean:.2f} "
        "(tpfc-active) replans per car-paper episode at ε = 0.05, against NMPC's solve at every one of "
        "its steps",
        replans_claim,
    ),
    Claim(
        'T-PFC re-plans "eight times lesser" than NMPC for ε > 0.25, in a physics simulator (Fig. 1(b))',
        "the paper counts T-PFC's re-plannings, and NMPC re-solves at every step: NMPC's mean NLP solves "
        "per episode over T-PFC's (its replans, failed ones included) in PyBullet at ε = "
        + ", ".join(f"{e:g}" for e in GRID if e > HIGH_NOISE)
        + ": "
        + _solves_ratios(),
        fewer_replans_claim,
    ),
    Claim(
        "T-LQR is near identical to NMPC too (Sec. VI)",
        f"median cost / NMPC's {_ratio('table1-car-paper', 'methods.tlqr')} on car-paper at ε = 0.05 with "
        f"replanning; {_ratio('fingerprint-quadrotor', 'table[method=tlqr,eps=0.1]')} on the quadrotor at "
        "ε = 0.1 without",
        tlqr_claim,
    ),
)


def measured_cell(claim: Claim, results: Results) -> str:
    """The claim's measured cell: its numbers filled in, and links to the experiments."""
    links = ", ".join(f"[{e}]({e}.md)" for e in claim.experiments())
    if not any(e in results for e in claim.experiments()):
        return f"{NOT_MEASURED} ({links})"
    text = REFERENCE.sub(lambda m: _render(Reference.parse(m.group(1)), results), claim.measured)
    return f"{text} ({links})"


def _render(ref: Reference, results: Results) -> str:
    try:
        return ref.render(results)
    except PathError:
        return "—"


def verdict_cell(claim: Claim, results: Results) -> str:
    return claim.verdict(results) or NOT_MEASURED
