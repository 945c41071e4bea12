"""How far a sweep's noise carries T-PFC's episodes into the exponentials of the cost.

Run: python benchmarks/barrier_regime.py SCENARIO STORE.sqlite [--method tpfc-active:no-replan]
     [--eps 0.004,0.008] [--runs 200]

The theory's expansions hold while every exponential term of the stage cost — a barrier
`Γ exp(−ρ dᵀEd + ρ)` or a soft state limit — is close to its own second-order model over the state
deviations the noise produces, i.e. while the exponent moves by much less than 1:
|∇ log b(x̄_t) · δx_t| ≪ 1. Per barrier this prints its largest value and the extreme eigenvalues
of its Hessian along the stored nominal (against the tracking weights W_x; a barrier is a bump,
concave along its level sets and near its ridge, so a nominal that crosses one where it is high
meets negative curvature larger than any weight of the cost), and per ε the 90th
percentile over the stored episodes of |∇ log b · δx| at the node where it is largest (among the
nodes where the barrier's curvature exceeds 1, i.e. where it matters). Values near 1 or above mean
the grid is not in the small-noise regime of that barrier.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import casadi as ca
import numpy as np

from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.experiments.store import Store

QUANTILE = 0.9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("store", type=Path)
    ap.add_argument("--method", default="tpfc-active:no-replan", help="stored method name")
    ap.add_argument("--eps", default=None, help="comma list (default: every stored ε)")
    ap.add_argument("--runs", type=int, default=None, help="first episodes only")
    args = ap.parse_args()
    sc, store = load_scenario(args.scenario), Store(args.store)
    pb, name = sc.problem, sc.name
    nominal = store.nominal(name, args.method)
    if nominal is None:
        raise SystemExit(f"{args.store}: no nominal of {args.method!r} for {name!r}")
    xbar = nominal[1]
    stored = sorted(store.outcomes(name, args.method))
    grid = stored if args.eps is None else [float(e) for e in args.eps.split(",")]
    deviations = {}
    for eps in grid:
        X = store.trajectories(name, args.method, eps)[: args.runs]
        deviations[eps] = X - xbar[None]
    print(f"{name}, {args.method}: tracking weights diag W_x = {np.diag(pb.cost.W_x)}")
    x = ca.SX.sym("x", pb.model.nx)
    for label, term in pb.cost.exponential_terms(pb.model, x):
        f = ca.Function("f", [x], [term, ca.gradient(ca.log(term), x), ca.hessian(term, x)[0]])
        value, grad, curvature, concave = [], [], [], []
        for xt in xbar:
            v, g, h = f(xt)
            value.append(float(v))
            grad.append(np.asarray(g).ravel())
            eig = np.linalg.eigvalsh(np.asarray(h))
            curvature.append(float(eig[-1]))
            concave.append(float(eig[0]))
        G, H, C = np.array(grad), np.array(curvature), np.array(concave)
        print(
            f"  {label}: value up to {max(value):.3g} (t = {int(np.argmax(value))}), Hessian eigenvalues "
            f"from {C.min():.3g} (t = {int(np.argmin(C))}) to {H.max():.3g} (t = {int(np.argmax(H))})"
        )
        if not (H > 1.0).any():
            continue
        for eps, dev in deviations.items():
            moved = np.quantile(np.abs(np.einsum("etn,tn->et", dev, G)), QUANTILE, axis=0)
            moved = np.where(H > 1.0, moved, 0.0)
            t = int(np.argmax(moved))
            share = f"{moved[t]:.3g} (t = {t}, {len(dev)} episodes)"
            print(f"    ε = {eps:g}: 90th percentile of |∇log b · δx| {share}")


if __name__ == "__main__":
    main()
