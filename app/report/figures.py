"""Figures and tables from a sweep store (matplotlib; each figure written as PNG and PDF).

cost against ε per method (mean with an inter-quartile band, and the median; log scale when the
costs span decades), cost normalised by the nominal's, collision rate and replans against ε, the
nominal and the averaged closed-loop controls (the paper's Fig. 3), closed-loop paths over the
world (Figs. 4–6), and the theory's fingerprint: |J_method − J_NMPC| against ε on log-log axes
with fitted slopes, pairing episodes on their common noise draws.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tpfc.app.experiments.store import Store
from tpfc.app.report.plots import plot_run
from tpfc.app.scenarios import Scenario


def _save(fig: plt.Figure, out: Path, stem: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.png", out / f"{stem}.pdf"]
    for p in paths:
        fig.savefig(p, dpi=120)
    plt.close(fig)
    return paths


def _per_method(store: Store, name: str) -> dict[str, dict[str, np.ndarray]]:
    """method -> arrays over ε of the stored summary (from Store.table)."""
    out: dict[str, dict[str, list]] = {}
    for method, eps, _runs, mean, median, _std, coll, _goal, replans in store.table(name):
        d = out.setdefault(method, {k: [] for k in ("eps", "mean", "median", "q1", "q3", "coll", "replans")})
        costs = np.array([c for c in store.costs(name, method)[eps].values() if np.isfinite(c)])
        d["eps"].append(eps)
        d["mean"].append(mean)
        d["median"].append(median)
        d["q1"].append(np.percentile(costs, 25) if costs.size else np.nan)
        d["q3"].append(np.percentile(costs, 75) if costs.size else np.nan)
        d["coll"].append(coll)
        d["replans"].append(replans)
    return {m: {k: np.asarray(v) for k, v in d.items()} for m, d in out.items()}


def fingerprint(
    store: Store, name: str, reference: str = "nmpc", max_eps: float = np.inf
) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """method -> (ε, |mean over paired episodes of J_method − J_ref|, fitted log-log slope), on
    the noise levels up to `max_eps` (the theory is a small-noise expansion)."""
    ref = store.costs(name, reference)
    out = {}
    for method in store.methods(name):
        if method == reference:
            continue
        mine = store.costs(name, method)
        eps_list, gaps = [], []
        for eps in sorted(set(mine) & set(ref)):
            keys = [
                k
                for k in mine[eps]
                if k in ref[eps] and np.isfinite(mine[eps][k]) and np.isfinite(ref[eps][k])
            ]
            if 0 < eps <= max_eps and keys:
                eps_list.append(eps)
                gaps.append(abs(np.mean([mine[eps][k] - ref[eps][k] for k in keys])))
        e, g = np.array(eps_list), np.array(gaps)
        ok = g > 0
        slope = float(np.polyfit(np.log(e[ok]), np.log(g[ok]), 1)[0]) if ok.sum() >= 2 else float("nan")
        out[method] = (e, g, slope)
    return out


def write_figures(store: Store, sc: Scenario, out: Path) -> list[Path]:
    """Every figure of the module docstring for the scenario's stored sweep; the files written."""
    name, written = sc.name, []
    data = _per_method(store, name)
    nominal_cost = {m: nom[0] for m in data if (nom := store.nominal(name, m)) is not None}

    fig, (ax, axn) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for method, d in data.items():
        (line,) = ax.plot(d["eps"], d["mean"], "o-", label=f"{method} mean")
        ax.fill_between(d["eps"], d["q1"], d["q3"], color=line.get_color(), alpha=0.15)
        ax.plot(d["eps"], d["median"], "--", color=line.get_color(), label=f"{method} median")
        if method in nominal_cost:
            axn.plot(d["eps"], d["mean"] / nominal_cost[method], "o-", label=method)
    for a in (ax, axn):
        values = np.concatenate([d["mean"] for d in data.values()])
        values = values[np.isfinite(values) & (values > 0)]
        if values.size and values.max() / values.min() > 100:
            a.set_yscale("log")
        a.set_xlabel("noise level ε")
    ax.set_ylabel("incurred cost")
    axn.set_ylabel("mean cost / nominal cost")
    ax.legend(fontsize=7)
    axn.legend(fontsize=7)
    ax.set_title(f"{name}: cost against noise (band: inter-quartile range)")
    written += _save(fig, out, f"{name}-cost")

    fig, (ax, axr) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for method, d in data.items():
        ax.plot(d["eps"], d["coll"], "o-", label=method)
        axr.plot(d["eps"], d["replans"], "o-", label=method)
    ax.set(xlabel="noise level ε", ylabel="collision rate", title=f"{name}: collisions")
    axr.set(xlabel="noise level ε", ylabel="replans per episode", title=f"{name}: replanning")
    axr.set_yscale("symlog")
    ax.legend(fontsize=7)
    written += _save(fig, out, f"{name}-collisions-replans")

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
            a.set_ylabel(cname)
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
            out / f"{name}-paths-{method}.png",
            xs,
            us,
            f"{name}: {method} at ε = {top}",
        )
        written.append(path)

    prints = fingerprint(store, name) if "nmpc" in data else {}
    if prints:
        fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
        for method, (e, g, slope) in prints.items():
            ok = g > 0
            ax.loglog(e[ok], g[ok], "o-", label=f"{method}: slope {slope:.2f}")
        ax.set(
            xlabel="noise level ε",
            ylabel="|J − J_NMPC| (paired episodes)",
            title=f"{name}: distance from NMPC",
        )
        ax.legend(fontsize=8)
        written += _save(fig, out, f"{name}-fingerprint")
    return written
