"""NMPC by real-time iterations (`nmpc-rti`): one SQP step of the shrinking-horizon NLP per control
period, as acados users run NMPC, instead of a solve to convergence.

Each period linearises the transcribed NLP (`controllers.transcription`) at the episode's current
iterate shifted to the period (stages before t switched off, their states chained to the predicted
x_t), with the measured state entering the QP only through the bound `Δx_t = x − x_t`, and takes
the full step of the QP

    min ½ Δwᵀ H Δw + ∇f(w)ᵀ Δw   s.t.  c(w) + ∇c(w)ᵀ Δw = 0,   lbw ≤ w + Δw ≤ ubw

solved by HPIPM's Riccati-based interior point method over the smallest of `WINDOWS` trailing
windows of the horizon that holds the remaining stages. H is the exact Hessian of the Lagrangian —
the costs' own Hessians (barriers and steering penalty included) and the dynamics' curvature
weighted by the multipliers — with each stage's block projected onto the positive semidefinite cone
(eigenvalues clipped at `MARGIN`), since the Riccati recursion needs convex blocks: on car-paper the
dynamics' curvature is most of it (without it the closed loop costs twenty times more), and
clipping follows NMPC more closely than mirroring the negative eigenvalues. The QP gets a fixed
budget of interior point iterations per period (`QP_OPTIONS`), the real-time property; a QP that
fails outright keeps the previous iterate's control, counted as a failed solve. The first period
after `plan` applies the converged nominal, like NMPC.
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from tpfc.controllers.nmpc import NMPC
from tpfc.controllers.planner import Plan, Planner, PlanningError
from tpfc.controllers.problem import Problem
from tpfc.controllers.transcription import Transcription

MARGIN = 1e-6  # smallest eigenvalue a stage block of the QP's Hessian is given
WINDOWS = 16  # QPs over the last N/16, 2N/16, … N stages: each period solves the smallest that fits
# HPIPM: at most 6 interior point iterations a period (its status 1, the cap, is a usable step)
QP_OPTIONS: dict[str, Any] = {
    "mode": "speed",
    "iter_max": 6,
    **dict.fromkeys(("res_g_max", "res_b_max", "res_d_max", "res_m_max"), 1e-6),
}
QP_USABLE = (0, 1)  # HPIPM's statuses: converged, iteration cap
RTI_STATUS = "Real_Time_Iteration"  # an SQP iterate, not an optimum: no gains are computed about it


class Buffered:
    """A compiled function evaluated in place on numpy arrays bound to it once: CasADi reads and
    writes them directly (`Function.buffer`), with no conversion of the thousands of nonzeros a
    period's QP moves. `inputs` are bound as given, the others to zeros (an unbound input is a null
    pointer that not every plugin checks for); every output gets an array in `out`."""

    def __init__(self, f: ca.Function, inputs: dict[str, np.ndarray]) -> None:
        self.buffer, self._evaluate = f.buffer()
        self.inputs = {name: inputs.get(name, np.zeros(f.nnz_in(name))) for name in f.name_in()}
        self.out = {name: np.zeros(f.nnz_out(name)) for name in f.name_out()}
        # CasADi's stubs ask for a byte size, which its binding takes from the view itself
        for name, array in self.inputs.items():
            self.buffer.set_arg(f.index_in(name), array.data)  # type: ignore[call-arg]
        for name, array in self.out.items():
            self.buffer.set_res(f.index_out(name), array.data)  # type: ignore[call-arg]

    def __call__(self) -> dict[str, Any]:
        """Evaluate; the statistics of the evaluation."""
        self._evaluate()
        return dict(self.buffer.stats())


class Window:
    """The QP over the last `size` stages of the horizon, its first state fixed by bounds: a period
    t ≥ N − size solves it with the stages before t switched off, so that a QP covers about the
    remaining horizon rather than all N stages. `prepare` evaluates at once everything the QP
    takes but the convexified Hessian — the Hessian's raw stage blocks, the gradient, the gaps'
    negatives and Jacobian, the step's bounds — into the arrays the QP reads."""

    def __init__(
        self, tr: Transcription, size: int, stage_hessian: ca.Function, terminal_hessian: ca.Function
    ) -> None:
        N, n, m = tr.N, tr.n, tr.m
        pb, first = tr.problem, N - size
        self.first, self.size = first, size
        w = tr.w[first * (n + m) :]
        stages = ca.reshape(w[: size * (n + m)], n + m, size)
        lam, x_meas = ca.SX.sym("lam", n, size), ca.SX.sym("x", n)
        gaps = ca.vec(tr.gaps[:, first:])
        active = ca.repmat(tr.active[first:].T, m, 1)  # switched-off stages hold their controls at 0
        free = ca.DM.inf(n, size)
        free_lower = ca.horzcat(x_meas - stages[:n, 0], -free[:, 1:])
        free_upper = ca.horzcat(x_meas - stages[:n, 0], free[:, 1:])
        u_lower = active * ca.repmat(ca.DM(pb.u_lower), 1, size) - stages[n:, :]
        u_upper = active * ca.repmat(ca.DM(pb.u_upper), 1, size) - stages[n:, :]
        prepare = ca.Function(
            "prepare",
            [tr.w, tr.p, lam, x_meas],
            [
                stage_hessian.map(size)(stages, lam),
                terminal_hessian(w[size * (n + m) :]),
                ca.gradient(tr.objective, w),
                -gaps,
                ca.jacobian(gaps, w),
                ca.vertcat(ca.vec(ca.vertcat(free_lower, u_lower)), -ca.DM.inf(n)),
                ca.vertcat(ca.vec(ca.vertcat(free_upper, u_upper)), ca.DM.inf(n)),
            ],
            ["w", "p", "lam", "x"],
            ["blocks", "terminal", "grad", "neg_gaps", "jac", "lower", "upper"],
        )
        blocks = [ca.Sparsity.dense(n + m, n + m)] * size + [ca.Sparsity.dense(n, n)]
        h_sparsity = ca.diagcat(*blocks)
        stage_dims = {"N": size, "nx": [n] * (size + 1), "nu": [m] * size + [0], "ng": [0] * (size + 1)}
        options: dict[str, Any] = {
            **stage_dims,
            "hpipm": QP_OPTIONS,
            "print_time": False,
            "error_on_fail": False,
        }
        qp = ca.conic("rti_qp", "hpipm", {"h": h_sparsity, "a": prepare.sparsity_out(4)}, options)
        sizes = {"w": tr.n_w, "p": prepare.nnz_in(1), "lam": n * size, "x": n}
        self.prepare = Buffered(prepare, {k: np.zeros(v) for k, v in sizes.items()})
        made = self.prepare.out
        self.h = np.zeros(h_sparsity.nnz())
        bound = {"h": self.h, "g": made["grad"], "a": made["jac"], "lba": made["neg_gaps"]}
        self._qp_inputs = bound | {"uba": made["neg_gaps"], "lbx": made["lower"], "ubx": made["upper"]}
        self._qp = qp

    def fresh_qp(self) -> Buffered:
        """The QP bound to this window's arrays, on a memory of its own: through one buffer HPIPM's
        memory carries each solve into the next, which under the iteration cap changes the step
        (the plain call starts afresh every time). A new buffer is cheap beside the solve."""
        return Buffered(self._qp, self._qp_inputs)


def _clipped(blocks: np.ndarray) -> np.ndarray:
    """Symmetric blocks (k, d, d) with their eigenvalues clipped at MARGIN."""
    eig, V = np.linalg.eigh(blocks)
    return (V * np.maximum(eig, MARGIN)[:, None, :]) @ V.transpose(0, 2, 1)


class SQPStep:
    """The linearisation functions and QP solvers of one problem, compiled once."""

    def __init__(self, transcription: Transcription, windows: int = WINDOWS) -> None:
        tr = self.tr = transcription
        pb, N, n, m = tr.problem, tr.N, tr.n, tr.m
        x, u, lam = ca.SX.sym("x", n), ca.SX.sym("u", m), ca.SX.sym("lam", n)
        xu = ca.vertcat(x, u)
        stage = pb.stage(x, u) - ca.dot(lam, pb.F(x, u))  # gap x_{k+1} − F(x_k, u_k): its curvature is −λᵀ∇²F
        stage_hessian = ca.Function("stage_hessian", [xu, lam], [ca.densify(ca.hessian(stage, xu)[0])])
        terminal_hessian = ca.Function(
            "terminal_hessian", [x], [ca.densify(ca.hessian(pb.terminal(x), x)[0])]
        )
        sizes = sorted({int(np.ceil(N * j / windows)) for j in range(1, windows + 1)})
        self._windows = [Window(tr, size, stage_hessian, terminal_hessian) for size in sizes]

    def _convexify(self, window: Window, off: int) -> None:
        """The QP's Hessian from `prepare`'s raw blocks, each stage block clipped to be convex; the
        first `off` stages are switched off (no cost, linear dynamics)."""
        n, d, size = self.tr.n, self.tr.n + self.tr.m, window.size
        raw = window.prepare.out["blocks"].reshape(size, d, d)  # column-major blocks, each symmetric
        blocks = window.h[: size * d * d].reshape(size, d, d)
        blocks[:off] = MARGIN * np.eye(d)
        blocks[off:] = _clipped(raw[off:])
        window.h[size * d * d :] = _clipped(window.prepare.out["terminal"].reshape(1, n, n)).ravel()

    def step(self, iterate: Plan, x: np.ndarray, t: int) -> Plan:
        """One SQP step from the iterate shifted to period t, towards the problem from state x."""
        tr, n, m = self.tr, self.tr.n, self.tr.m
        start = time.perf_counter()
        window = next(w for w in self._windows if w.first <= t)
        first = window.first * (n + m)
        xs, us = iterate.x.copy(), iterate.u.copy()
        xs[:t], us[:t] = xs[t], 0.0  # stages before t switched off, chained to the predicted x_t
        args = window.prepare.inputs
        args["w"][:] = w = tr.pack(xs, us)
        args["p"][:] = tr.parameters(xs[0], t)
        args["lam"][:] = iterate.lam_g[n * (window.first + 1) :]
        args["x"][:] = x
        window.prepare()
        self._convexify(window, t - window.first)
        qp = window.fresh_qp()
        stats = qp()
        result = qp.out
        if stats["return_status"] not in QP_USABLE or not np.all(np.isfinite(result["x"])):
            raise PlanningError(str(stats["return_status"]), f"RTI QP at t={t}", "hpipm")
        w[first:] += result["x"]
        new_x, new_u = tr.unpack(w)
        new_x[: window.first] = new_x[window.first]
        lam_x = np.r_[np.zeros(first), result["lam_x"]]
        lam_g = iterate.lam_g.copy()
        lam_g[: n * (window.first + 1)] = np.tile(lam_x[first : first + n], window.first + 1)
        lam_g[n * (window.first + 1) :] = result["lam_a"]
        return Plan(
            x=new_x,
            u=new_u,
            t0=t,
            cost=float(tr.problem.trajectory_cost(new_x[None], new_u[None])[0]),
            status=RTI_STATUS,
            iterations=int(stats["iter_count"]),
            solve_time_s=time.perf_counter() - start,
            lam_g=lam_g,
            lam_u=tr.control_part(lam_x),
            solver="hpipm",
        )


class RTI(NMPC):
    """NMPC with one SQP step per control period (real-time iterations), batched over episodes."""

    def __init__(
        self,
        problem: Problem,
        guess: tuple[np.ndarray, np.ndarray],
        planner: Planner | None = None,
        *,
        name: str = "RTI",
    ) -> None:
        super().__init__(problem, guess, planner, name=name)
        self._step: SQPStep | None = None

    @property
    def sqp(self) -> SQPStep:
        if self._step is None:
            self._step = SQPStep(self.planner.transcription)
        return self._step

    def build(self) -> None:
        """Compile the planner's cold solver (the nominal) and the QP of the real-time iterations."""
        self.planner.build()
        _ = self.sqp

    def _solve(self, x: np.ndarray, t: int, previous: Plan) -> Plan:
        return self.sqp.step(previous, x, t)

    def _short(self, plan: Plan) -> bool:
        """A real-time iteration is one SQP step, never an optimum by design: only a QP that fails
        outright counts as a failed solve."""
        return False
