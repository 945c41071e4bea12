"""The fingerprint per episode and the numerical floor: on gaps of a known order the median
per-episode slope is that order where the antithetic mean gap's is not; the floor is measured by
re-solving the nominal (and at ε = 0 where a sweep ran it) and flags the ε whose gaps come within
ten floors of it; a sweep's tight tolerance is kept in its store."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import fabricated, scenario
from tpfc.app.experiments.floor import FACTOR, measure_floor
from tpfc.app.experiments.report import report
from tpfc.app.experiments.store import Store
from tpfc.app.experiments.sweep import sweep


def odd_and_even_gaps(path: Path) -> Store:
    """Antithetic pairs whose gap to NMPC is odd in the noise for `cubic` (±d ε³ within a pair, plus
    a mean ε⁴) and even for `square` (e ε², the same within a pair)."""
    store = Store(path)
    store.claim_noise("antithetic")
    rng = np.random.default_rng(7)
    d, e = rng.lognormal(size=20), rng.lognormal(size=20)
    sign = np.where(np.arange(40) % 2, -1.0, 1.0)
    for eps in (0.01, 0.02, 0.04, 0.08):
        ref = 100.0 + 5.0 * np.repeat(d, 2) * eps**2
        store.add(fabricated(list(ref)), scenario="s", method="nmpc", eps=eps)
        cubic = ref + sign * np.repeat(d, 2) * eps**3 + eps**4
        store.add(fabricated(list(cubic)), scenario="s", method="cubic", eps=eps)
        square = ref + np.repeat(e, 2) * eps**2
        store.add(fabricated(list(square)), scenario="s", method="square", eps=eps)
    return store


def test_the_median_per_episode_gap_has_the_gaps_order_where_the_mean_gap_loses_its_odd_term(
    tmp_path: Path,
) -> None:
    rep = report(odd_and_even_gaps(tmp_path / "g.sqlite"), "s", ["cubic", "square", "nmpc"])
    cubic, square = rep.episode_gaps["cubic"], rep.episode_gaps["square"]
    assert cubic.slope == pytest.approx(3.0, abs=0.02) and square.slope == pytest.approx(2.0)
    assert cubic.ci[0] > square.ci[1] and cubic.episodes == square.episodes == 40
    assert rep.slopes["cubic"].slope == pytest.approx(4.0, abs=1e-3)  # the pairs cancel ε³ in the mean
    assert np.all(cubic.median_ci[:, 0] <= cubic.median_abs_gap)
    assert np.all(cubic.median_abs_gap <= cubic.median_ci[:, 1])
    payload = rep.to_json()["episode_gap_slopes"]
    assert isinstance(payload, dict) and set(payload["cubic"]) >= {"slope", "ci", "eps", "median_abs_gap"}
    assert rep.floor is None and payload["cubic"]["within_floor"] == [False] * 4


def test_the_floor_flags_the_noise_levels_whose_gaps_are_within_ten_floors(tmp_path: Path) -> None:
    store = odd_and_even_gaps(tmp_path / "f.sqlite")
    measure_floor(store, scenario("quadrotor"))  # the real re-solve, noted under quadrotor's name
    noted = json.loads(str(store.noted("floor:quadrotor")))
    assert noted["tight_tol"] == pytest.approx(1e-11) and noted["tight_status"] == "Solve_Succeeded"
    assert 0 < abs(noted["cost"] - noted["tight_cost"]) < 1e-3 * abs(noted["cost"])
    # a floor for the synthetic scenario between the cubic gaps at ε = 0.01 and 0.02
    gaps = report(store, "s", ["cubic", "nmpc"]).episode_gaps["cubic"].median_abs_gap
    floor = float(np.sqrt(gaps[0] * gaps[1])) / FACTOR
    store.note("floor:s", json.dumps(noted | {"cost": 1.0, "tight_cost": 1.0 + floor}))
    rep = report(store, "s", ["cubic", "nmpc"])
    assert rep.floor is not None and rep.floor.resolve == pytest.approx(floor)
    assert rep.within_floor("cubic", rep.episode_gaps["cubic"].median_abs_gap) == [True, False, False, False]
    assert rep.to_json()["floor"]["factor"] == FACTOR  # type: ignore[index]


def test_a_sweep_at_a_tight_tolerance_keeps_it_in_the_store_and_reads_its_floor_at_zero_noise(
    tmp_path: Path,
) -> None:
    methods = ["tpfc-active", "nmpc"]
    args = {"methods": methods, "grid": [0.0, 0.05], "runs": 2, "workers": 1, "progress": False}
    store = sweep("quadrotor", **args, store_path=tmp_path / "t.sqlite", replan=False, tol=1e-10)
    assert store.setting("tol") == "1e-10"
    rep = report(store, "quadrotor", methods, replan=False)
    assert rep.tol == 1e-10 and rep.floor is not None
    assert rep.floor.tol == 1e-10 and rep.floor.tight_tol == pytest.approx(1e-13)
    # at ε = 0 the two closed loops differ by the solves' accuracy alone
    assert 0 <= rep.floor.zero_noise["tpfc-active"] < 1e-3
    assert rep.floor.of("tpfc-active") >= rep.floor.zero_noise["tpfc-active"]
    with pytest.raises(ValueError, match=r"t\.sqlite: a sweep at planner tolerance 1e-10 .* --tol 1e-10"):
        sweep("quadrotor", **args, store_path=tmp_path / "t.sqlite", replan=False)
