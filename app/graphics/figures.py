"""Figures from a sweep store (matplotlib; each figure written as PNG and PDF).

The median cost against ε per method with its 95 % bootstrap band (a diverged episode ranks
worst; log scale when the costs span decades), the median normalised by the method's nominal
cost, the collision rate with its Wilson band and the replans against ε, the online NLP solves
per episode (mean, bootstrap band) beside the goal rate (Wilson band) against ε — the paper's
Fig. 1(b), NMPC's solve at every step against T-PFC's replans —, the nominal and the averaged
closed-loop controls (the paper's Fig. 3), closed-loop paths over the world
(Figs. 4–6), and the theory's fingerprint: |mean paired J − J_NMPC| on the clean episodes
against ε on log-log axes, with the fitted slopes and their bootstrap intervals, and dashed the
median per-episode |J − J_NMPC| with its band and slope (`experiments.analysis`), beside the same
in the states (`experiments.separation`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tpfc.app.domain.scenarios import Scenario
from tpfc.app.experiments.analysis import Row, episode_gaps, fingerprint, table
from tpfc.app.experiments.query import EVERYTHING, Query, Selection
from tpfc.app.experiments.separation import separations
from tpfc.app.experiments.store import Store
from tpfc.app.graphics.plots import control_label, plot_run


def _save(fig: plt.Figure, out: Path, stem: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.png", out / f"{stem}.pdf"]
    for p in paths:
        fig.savefig(p, dpi=120)
    plt.close(fig)
    return paths


def _per_method(rows: list[Row]) -> dict[str, dict[str, np.ndarray]]:
    """method -> arrays over ε of the sweep table's statistics (from `analysis.table`)."""
    out: dict[str, dict[str, list]] = {}
    for r in rows:
        d, s = out.setdefault(r.method, {}), r.summary
        for key, value in (
            ("eps", r.eps),
            ("median", s.cost_median),
            ("median_lo", s.cost_median_ci[0]),
            ("median_hi", s.cost_median_ci[1]),
            ("coll", s.collision_rate),
            ("coll_lo", s.collision_rate_ci[0]),
            ("coll_hi", s.collision_rate_ci[1]),
            ("replans", s.replans_mean),
            ("solves", s.online_solves_mean),
            ("solves_lo", s.online_solves_mean_ci[0]),
            ("solves_hi", s.online_solves_mean_ci[1]),
            ("goal", s.goal_rate),
            ("goal_lo", s.goal_rate_ci[0]),
            ("goal_hi", s.goal_rate_ci[1]),
        ):
            d.setdefault(key, []).append(value)
    return {m: {k: np.asarray(v, dtype=float) for k, v in d.items()} for m, d in out.items()}


def _log_if_wide(ax: plt.Axes, values: np.ndarray) -> None:
    finite = values[np.isfinite(values) & (values > 0)]
    if finite.size and finite.max() / finite.min() > 100:
        ax.set_yscale("log")


def _solves_figure(data: dict[str, dict[str, np.ndarray]], out: Path, *, stem: str, title: str) -> list[Path]:
    """The paper's Fig. 1(b): online solves per episode against ε, where the goal rate beside it
    shows up to which noise the counts are those of episodes that still reach the goal."""
    fig, (ax, axg) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for method, d in data.items():
        (line,) = ax.plot(d["eps"], d["solves"], "o-", label=method)
        ax.fill_between(d["eps"], d["solves_lo"], d["solves_hi"], color=line.get_color(), alpha=0.15)
        axg.plot(d["eps"], d["goal"], "o-", color=line.get_color(), label=method)
        axg.fill_between(d["eps"], d["goal_lo"], d["goal_hi"], color=line.get_color(), alpha=0.15)
    ax.set_yscale("symlog", linthresh=0.1)  # T-PFC's few replans and NMPC's hundreds of solves
    ax.set(xlabel="noise level ε", ylabel="online NLP solves per episode (mean)")
    ax.set_title(f"{title}: solves online (band: 95 % bootstrap)")
    axg.set(xlabel="noise level ε", ylabel="goal rate", ylim=(-0.02, 1.02))
    axg.set_title("episodes reaching the goal (band: Wilson 95 %)")
    ax.legend(fontsize=7)
    return _save(fig, out, stem)


def write_figures(
    store: Store,
    sc: Scenario,
    out: Path,
    *,
    methods: list[str] | None = None,
    selection: Selection = EVERYTHING,
) -> list[Path]:
    """Every figure of the module docstring for the scenario's stored sweep of `methods` (default:
    every stored method) over the selected episodes; the files written."""
    name, written = sc.name, []
    methods = methods or sorted(store.methods(name))
    q = Query(store, name, methods, selection=selection)
    data = _per_method(table(q))
    nominal_cost = {m: nom[0] for m in data if (nom := store.nominal(name, m)) is not None}

    fig, (ax, axn) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for method, d in data.items():
        (line,) = ax.plot(d["eps"], d["median"], "o-", label=method)
        hi = np.where(np.isfinite(d["median_hi"]), d["median_hi"], np.nan)  # an unbounded CI: no band
        ax.fill_between(d["eps"], d["median_lo"], hi, color=line.get_color(), alpha=0.15)
        if method in nominal_cost:
            axn.plot(d["eps"], d["median"] / nominal_cost[method], "o-", label=method)
    medians = np.concatenate([d["median"] for d in data.values()])
    _log_if_wide(ax, medians)
    _log_if_wide(axn, medians)
    for a in (ax, axn):
        a.set_xlabel("noise level ε")
        a.legend(fontsize=7)
    ax.set_ylabel("median incurred cost")
    axn.set_ylabel("median cost / nominal cost")
    ax.set_title(f"{name}: median cost (band: 95 % bootstrap interval)")
    written += _save(fig, out, f"{name}-cost")

    fig, (ax, axr) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for method, d in data.items():
        (line,) = ax.plot(d["eps"], d["coll"], "o-", label=method)
        ax.fill_between(d["eps"], d["coll_lo"], d["coll_hi"], color=line.get_color(), alpha=0.15)
        axr.plot(d["eps"], d["replans"], "o-", label=method)
    ax.set(xlabel="noise level ε", ylabel="collision rate", title=f"{name}: collisions (band: Wilson 95 %)")
    axr.set(xlabel="noise level ε", ylabel="replans per episode", title=f"{name}: replanning")
    axr.set_yscale("symlog")
    ax.legend(fontsize=7)
    written += _save(fig, out, f"{name}-collisions-replans")
    written += _solves_figure(data, out, stem=f"{name}-solves", title=f"{name} ({store.plant()})")

    top = max(max(d["eps"]) for d in data.values())
    model = sc.problem.model
    fig, axes = plt.subplots(model.nu, 1, figsize=(8, 2.2 * model.nu), constrained_layout=True, squeeze=False)
    t = np.arange(sc.problem.N) * model.dt
    shown: list[np.ndarray] = []  # methods planned by the same Ipopt solve share a nominal: draw it once
    for method in data:
        nom, nominal_u = store.nominal(name, method), None
        if nom is not None and not any(np.array_equal(nom[2], u) for u in shown):
            nominal_u = nom[2]
            shown.append(nominal_u)
        controls = store.controls(name, method, top)
        for i, cname in enumerate(model.control_names):
            a = axes[i, 0]
            (line,) = a.plot(t, controls[..., i].mean(axis=0), label=f"{method} closed loop (mean)")
            if nominal_u is not None:
                a.plot(t, nominal_u[:, i], ":", color=line.get_color(), label=f"{method} nominal")
            a.set_ylabel(control_label(cname))
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(f"{name}: nominal and averaged closed-loop controls at ε = {top}")
    written += _save(fig, out, f"{name}-controls")

    for method in data:
        nom = store.nominal(name, method)
        if nom is None:
            continue
        xs, us = store.trajectories(name, method, top), store.controls(name, method, top)
        path = plot_run(
            sc.problem,
            sc.summary_meshes(),
            nom[1],
            nom[2],
            out=out / f"{name}-paths-{method.replace(':', '-')}.png",
            driven_x=xs,
            driven_u=us,
            title=f"{name}: {method} at ε = {top}",
        )
        written.append(path)

    prints = fingerprint(q)
    if prints:
        apart, each = separations(q), episode_gaps(q)
        fig, (ax, axs) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
        for method, fit in prints.items():
            ok = np.isfinite(fit.gap) & (fit.gap > 0)
            label = f"{method}: slope {fit.slope:.2f} [{fit.ci[0]:.2f}, {fit.ci[1]:.2f}]"
            (line,) = ax.loglog(fit.eps[ok], fit.gap[ok], "o-", label=label)
            if method in each:
                g = each[method]
                label = f"{method} per episode: slope {g.slope:.2f} [{g.ci[0]:.2f}, {g.ci[1]:.2f}]"
                ax.loglog(g.eps, g.median_abs_gap, "s--", color=line.get_color(), label=label)
                hi = np.where(np.isfinite(g.median_ci[:, 1]), g.median_ci[:, 1], np.nan)
                ax.fill_between(g.eps, g.median_ci[:, 0], hi, color=line.get_color(), alpha=0.1)
            if method in apart:
                sep = apart[method]
                label = f"{method}: slope {sep.slope:.2f} [{sep.ci[0]:.2f}, {sep.ci[1]:.2f}]"
                axs.loglog(sep.eps, sep.median, "o-", color=line.get_color(), label=label)
                axs.fill_between(sep.eps, *sep.median_ci.T, color=line.get_color(), alpha=0.15)
        ax.set(
            xlabel="noise level ε",
            ylabel="|mean paired J − J_NMPC| (clean episodes); dashed: median |J − J_NMPC|",
            title=f"{name}: distance from NMPC in cost",
        )
        axs.set(
            xlabel="noise level ε",
            ylabel="median max_t ‖x − x_NMPC‖∞ (band: 95 %)",
            title="in the states",
        )
        ax.legend(fontsize=8)
        axs.legend(fontsize=8)
        written += _save(fig, out, f"{name}-fingerprint")
    return written
