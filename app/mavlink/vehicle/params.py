"""The vehicle's tunables, served by the MAVLink parameter protocol.

Each parameter has a range (the simulator's tunables from `tpfc.app.domain.limits`, the table the
command line checks too) and a rule for when it may change; a set outside either is refused
with the reason. Control bounds may be tightened but never widened past the scenario's (the
URDF's actuators and the planner's problem are sized for them); the control period is the
model's time step and is read-only. Noise, friction and seed take effect at the next arming; the
failsafe timeout and the lockstep retry interval at once. The retry interval comes after the
others, so the indices of the parameters before it are those of the vehicles that had no retries,
and the read-only SIM_LOCKSTEP after it: whether the vehicle waits for each control, which tells a
companion whether it may solve its replans beside the loop (real time) or must keep the closed
loop deterministic (lockstep).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpfc.app.domain.limits import LIMITS, Limit
from tpfc.app.domain.scenarios import Scenario
from tpfc.app.mavlink.vehicle.arming import RETRY_S


@dataclass
class Param:
    name: str
    value: float
    limit: Limit  # its range: the one table's for the simulator's tunables
    doc: str
    read_only: bool = False
    disarmed_only: bool = True
    planning: bool = False  # the companion must re-plan when it changes


class ParamError(ValueError):
    """A refused PARAM_SET; the message says why."""


def _tunable(key: str, value: float, doc: str, **rules: bool) -> Param:
    limit = LIMITS[key]
    assert limit.param is not None
    return Param(limit.param, float(value), limit, doc, **rules)


class Params:
    """An ordered table of parameters (index order is the PARAM_VALUE index)."""

    def __init__(
        self,
        sc: Scenario,
        *,
        eps: float,
        friction: float,
        seed: int,
        timeout: float,
        retry: float = RETRY_S,
        lockstep: bool = False,
    ) -> None:
        pb = sc.problem
        dt = Limit("CTL_PERIOD", "CTL_PERIOD", pb.model.dt, pb.model.dt, unit="s")
        table = [
            _tunable("eps", eps, "actuator noise level ε (σ = max |bound|)"),
            _tunable("friction", friction, "ground and obstacle friction μ"),
            _tunable("seed", seed, "seed of the actuator noise"),
            _tunable("failsafe_timeout", timeout, "armed with no control this long (s) → failsafe",
                     disarmed_only=False),
            _tunable("replan_threshold", sc.spec.replan.threshold, "replan threshold on the cost fraction",
                     planning=True),
            Param("CTL_PERIOD", pb.model.dt, dt, "control period (s)", read_only=True),
        ]  # fmt: skip
        for i, (lo, hi) in enumerate(zip(pb.u_lower, pb.u_upper, strict=True)):
            mid = 0.5 * (lo + hi)
            name = pb.model.control_names[i]
            for end, value, span in (("MIN", lo, (lo, mid)), ("MAX", hi, (mid, hi))):
                key = f"CTL_U{i}_{end}"
                limit = Limit(key, key, float(span[0]), float(span[1]))
                doc = f"{'lower' if end == 'MIN' else 'upper'} bound of {name}"
                table.append(Param(key, float(value), limit, doc, planning=True))
        table.append(_tunable("retry_interval", retry, "lockstep: no control this long (s) → the state again",
                              disarmed_only=False))  # fmt: skip
        mode = float(lockstep)
        step = Limit("SIM_LOCKSTEP", "SIM_LOCKSTEP", mode, mode)
        table.append(Param("SIM_LOCKSTEP", mode, step, "1: lockstep, 0: real time", read_only=True))
        self.table = table
        self.index = {p.name: i for i, p in enumerate(table)}
        self.nu = pb.model.nu

    def __getitem__(self, name: str) -> float:
        return self.table[self.index[name]].value

    def get(self, name: str) -> float | None:
        return self[name] if name in self.index else None

    def __len__(self) -> int:
        return len(self.table)

    def set(self, name: str, value: float, armed: bool) -> Param:
        """Change a parameter or raise ParamError with the reason."""
        if name not in self.index:
            raise ParamError(f"{name}: no such parameter")
        p = self.table[self.index[name]]
        if p.read_only:
            raise ParamError(f"{name}: read-only")
        why = p.limit.problem(value)
        if why is not None:
            raise ParamError(f"{name}: {why}")
        if armed and p.disarmed_only:
            raise ParamError(f"{name}: can only change while disarmed")
        if name.startswith("CTL_U"):
            i, other = int(name[5]), "MAX" if name.endswith("MIN") else "MIN"
            partner = self[f"CTL_U{i}_{other}"]
            if (other == "MAX" and value >= partner) or (other == "MIN" and value <= partner):
                raise ParamError(f"{name}: {value:g} would leave no room between the bounds")
        p.value = float(value)
        return p

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([self[f"CTL_U{i}_MIN"] for i in range(self.nu)])
        hi = np.array([self[f"CTL_U{i}_MAX"] for i in range(self.nu)])
        return lo, hi
