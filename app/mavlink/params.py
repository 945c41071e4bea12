"""The vehicle's tunables, served by the MAVLink parameter protocol.

Each parameter has a range and a rule for when it may change; a set outside either is refused
with the reason. Control bounds may be tightened but never widened past the scenario's (the
URDF's actuators and the planner's problem are sized for them); the control period is the
model's time step and is read-only. Noise, friction and seed take effect at the next arming.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpfc.app.scenarios import Scenario


@dataclass
class Param:
    name: str
    value: float
    lower: float
    upper: float
    doc: str
    read_only: bool = False
    disarmed_only: bool = True
    planning: bool = False  # the companion must re-plan when it changes
    whole: bool = False


class ParamError(ValueError):
    """A refused PARAM_SET; the message says why."""


class Params:
    """An ordered table of parameters (index order is the PARAM_VALUE index)."""

    def __init__(self, sc: Scenario, eps: float, friction: float, seed: int, timeout: float) -> None:
        pb = sc.problem
        table = [
            Param("TPFC_EPS", eps, 0.0, 1.0, "actuator noise level ε (σ = max |bound|)"),
            Param("SIM_FRICTION", friction, 0.05, 2.0, "ground and obstacle friction μ"),
            Param("SIM_SEED", float(seed), 0.0, 2.0**24, "seed of the actuator noise", whole=True),
            Param(
                "FS_TIMEOUT",
                timeout,
                0.05,
                60.0,
                "armed with no control this long (s) → failsafe",
                disarmed_only=False,
            ),
            Param(
                "TPFC_REPLAN_THR",
                sc.spec.replan.threshold,
                0.0,
                100.0,
                "replan threshold on the cost fraction",
                planning=True,
            ),
            Param("CTL_PERIOD", pb.model.dt, pb.model.dt, pb.model.dt, "control period (s)", read_only=True),
        ]
        for i, (lo, hi) in enumerate(zip(pb.u_lower, pb.u_upper, strict=True)):
            mid = 0.5 * (lo + hi)
            name = pb.model.control_names[i]
            table.append(
                Param(f"CTL_U{i}_MIN", float(lo), float(lo), mid, f"lower bound of {name}", planning=True)
            )
            table.append(
                Param(f"CTL_U{i}_MAX", float(hi), mid, float(hi), f"upper bound of {name}", planning=True)
            )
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
        if not np.isfinite(value) or not p.lower <= value <= p.upper:
            raise ParamError(f"{name}: {value:g} outside [{p.lower:g}, {p.upper:g}]")
        if armed and p.disarmed_only:
            raise ParamError(f"{name}: can only change while disarmed")
        if p.whole and value != int(value):
            raise ParamError(f"{name}: {value:g} is not a whole number")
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
