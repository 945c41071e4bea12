"""CasADi SX functions evaluated by numpy over a whole batch of points at once.

Called on M columns, a CasADi function runs its virtual machine once per column (and builds a
map for the call); the Monte Carlo runner evaluates the dynamics on a batch of episodes at every
step and the costs on every episode-step. `NumpyFunction` reads an SX function's instruction list
once and generates Python source with one numpy statement per instruction, in CasADi's order and
on CasADi's operations, so each instruction runs once over all M columns. Arithmetic (+ − × ÷) is
the same IEEE operation in both; the transcendental functions are numpy's and the C library's,
which agree to the last bit or so (`tests/test_fast_paths.py` holds the two to 1e-12).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import casadi as ca
import numpy as np

# CasADi operation → numpy expression of its work-vector operands {0}, {1}; comparisons give 0/1
EXPRESSIONS: dict[int, str] = {
    ca.OP_ADD: "{0} + {1}",
    ca.OP_SUB: "{0} - {1}",
    ca.OP_MUL: "{0} * {1}",
    ca.OP_DIV: "{0} / {1}",
    ca.OP_NEG: "-{0}",
    ca.OP_TWICE: "2.0 * {0}",
    ca.OP_SQ: "{0} * {0}",
    ca.OP_INV: "1.0 / {0}",
    ca.OP_SQRT: "np.sqrt({0})",
    ca.OP_POW: "np.power({0}, {1})",
    ca.OP_CONSTPOW: "np.power({0}, {1})",
    ca.OP_EXP: "np.exp({0})",
    ca.OP_EXPM1: "np.expm1({0})",
    ca.OP_LOG: "np.log({0})",
    ca.OP_LOG1P: "np.log1p({0})",
    ca.OP_SIN: "np.sin({0})",
    ca.OP_COS: "np.cos({0})",
    ca.OP_TAN: "np.tan({0})",
    ca.OP_ASIN: "np.arcsin({0})",
    ca.OP_ACOS: "np.arccos({0})",
    ca.OP_ATAN: "np.arctan({0})",
    ca.OP_ATAN2: "np.arctan2({0}, {1})",
    ca.OP_SINH: "np.sinh({0})",
    ca.OP_COSH: "np.cosh({0})",
    ca.OP_TANH: "np.tanh({0})",
    ca.OP_ASINH: "np.arcsinh({0})",
    ca.OP_ACOSH: "np.arccosh({0})",
    ca.OP_ATANH: "np.arctanh({0})",
    ca.OP_HYPOT: "np.hypot({0}, {1})",
    ca.OP_FABS: "np.abs({0})",
    ca.OP_SIGN: "np.sign({0})",
    ca.OP_COPYSIGN: "np.copysign({0}, {1})",
    ca.OP_FLOOR: "np.floor({0})",
    ca.OP_CEIL: "np.ceil({0})",
    ca.OP_FMOD: "np.fmod({0}, {1})",
    ca.OP_FMIN: "np.fmin({0}, {1})",
    ca.OP_FMAX: "np.fmax({0}, {1})",
    ca.OP_LT: "1.0 * ({0} < {1})",
    ca.OP_LE: "1.0 * ({0} <= {1})",
    ca.OP_EQ: "1.0 * ({0} == {1})",
    ca.OP_NE: "1.0 * ({0} != {1})",
    ca.OP_NOT: "1.0 * ({0} == 0)",
    ca.OP_AND: "1.0 * (({0} != 0) & ({1} != 0))",
    ca.OP_OR: "1.0 * (({0} != 0) | ({1} != 0))",
    ca.OP_IF_ELSE_ZERO: "np.where({0} != 0, {1}, 0.0)",
}


class UnsupportedOperationError(ValueError):
    """No numpy code stands for the function here: an operation without an exact numpy twin (erf,
    IEEE remainder), an MX function, or matrix-shaped inputs or outputs."""


class NumpyFunction:
    """An SX function of column-vector inputs and outputs, batched: (M, n_i) arrays → (M, n_o) arrays."""

    def __init__(self, f: ca.Function) -> None:
        if not f.is_a("SXFunction"):
            raise UnsupportedOperationError(f"{f.name()} is not an SX function")
        for k in range(f.n_in()):
            if f.size2_in(k) != 1 or not f.sparsity_in(k).is_dense():
                raise UnsupportedOperationError(f"{f.name()}: input {k} is not a dense column vector")
        for k in range(f.n_out()):
            if f.size2_out(k) != 1:
                raise UnsupportedOperationError(f"{f.name()}: output {k} is not a column vector")
        self.function, self.sizes_out = f, [f.size1_out(k) for k in range(f.n_out())]
        namespace: dict[str, Any] = {"np": np}
        exec(compile(self._source(f, namespace), f"<numpy {f.name()}>", "exec"), namespace)
        self._evaluate: Callable[..., tuple[np.ndarray, ...]] = namespace["evaluate"]

    def __reduce__(self) -> tuple[type[NumpyFunction], tuple[ca.Function]]:
        """Pickled as its CasADi function (generated code does not pickle): translated again on load."""
        return NumpyFunction, (self.function,)

    def _source(self, f: ca.Function, constants: dict[str, Any]) -> str:
        """`evaluate(batch, i0, i1, …)` on inputs (n_i, M or 1), filling outputs (n_o, M) row by row
        (batch = (M,)); on vectors (n_i,) with batch = () it runs on numpy scalars."""
        ins = "".join(f", i{k}" for k in range(f.n_in()))
        lines = [f"def evaluate(batch{ins}):"]
        lines += [f"    o{k} = np.zeros(({n},) + batch)" for k, n in enumerate(self.sizes_out)]
        rows = [f.sparsity_out(k).row() for k in range(f.n_out())]
        for k in range(f.n_instructions()):
            op, args, res = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
            if op == ca.OP_INPUT:  # args: (input, nonzero) of a dense column, so the nonzero is the row
                lines.append(f"    w{res[0]} = i{args[0]}[{args[1]}]")
            elif op == ca.OP_OUTPUT:
                lines.append(f"    o{res[0]}[{rows[res[0]][res[1]]}] = w{args[0]}")
            elif op == ca.OP_CONST:
                constants[f"c{k}"] = float(f.instruction_constant(k))
                lines.append(f"    w{res[0]} = c{k}")
            elif op in EXPRESSIONS:
                lines.append(f"    w{res[0]} = " + EXPRESSIONS[op].format(*(f"w{a}" for a in args)))
            else:
                raise UnsupportedOperationError(f"{f.name()}: CasADi operation {op} has no numpy twin here")
        lines.append("    return (" + "".join(f"o{k}, " for k in range(f.n_out())) + ")")
        return "\n".join(lines) + "\n"

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        """Each output (M, n_o) for inputs (M or 1, n_i) (a vector is a batch of one); IEEE
        semantics without warnings, as in CasADi."""
        rows = [np.atleast_2d(np.asarray(a, dtype=float)) for a in args]
        M = max(r.shape[0] for r in rows)
        with np.errstate(all="ignore"):
            if M == 1:  # numpy scalars: a tenth of the overhead, the very same per-element loops
                return [out[None] for out in self._evaluate((), *(r[0] for r in rows))]
            columns = (np.ascontiguousarray(r.T) for r in rows)
            return [out.T for out in self._evaluate((M,), *columns)]


def casadi_rows(f: ca.Function, *args: np.ndarray) -> list[np.ndarray]:
    """CasADi's own evaluation of `f` over the rows of (M, n_i) inputs, as (M, n_o) outputs."""
    return [np.asarray(out).T for out in f.call([np.atleast_2d(np.asarray(a, dtype=float)).T for a in args])]


def batched(f: ca.Function) -> Callable[..., Sequence[np.ndarray]]:
    """`f` over a batch by numpy where every operation translates, else by CasADi itself."""
    try:
        return NumpyFunction(f)
    except UnsupportedOperationError:
        return partial(casadi_rows, f)
