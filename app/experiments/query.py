"""What a report reads from a sweep's store: the scenario, the methods, the reference, which
episodes (`Selection`: the ε grid, seed and runs asked for, whatever else the store holds), and the
bootstrap's groups (antithetic pairs resample together)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass

import numpy as np

from tpfc.app.domain.methods import REFERENCE
from tpfc.app.experiments.outcomes import Key, Outcomes
from tpfc.app.experiments.store import Store
from tpfc.app.plants.model import pair_of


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
    _: KW_ONLY
    reference: str = REFERENCE.name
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

    def paired_streams(self, data: dict[str, dict[float, Outcomes]], grid: list[float]) -> set[Key]:
        """The episodes (seed, episode) every method holds at every ε of the grid; in an antithetic
        store whole pairs only (a pair whose mirror is missing is lost whole)."""
        keys = set.intersection(*(set(d[e].keys) for d in data.values() for e in grid))
        if self.store.noise() == "antithetic":
            keys = {(s, e) for s, e in keys if (s, e ^ 1) in keys}
        return keys


def groups(store: Store, keys: list[Key]) -> np.ndarray | None:
    """The bootstrap's group of each (seed, episode): its antithetic pair in an antithetic store,
    None (every episode its own) otherwise."""
    if store.noise() != "antithetic":
        return None
    label: dict[tuple[int, int], int] = {}
    return np.array([label.setdefault((s, pair_of(e)), len(label)) for s, e in keys], dtype=int)
