"""Sweeps, Monte Carlo and bench on the PyBullet plant: every method incl. NMPC on a generated
world, the same episodes as `mc --plant physics`, the store keyed by plant, the online solves
counted; the issue's car run (slow)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import strict_load, tpfc
from tests.worldgen import generate_world
from tpfc.app.api import monte_carlo
from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.experiments.report import report
from tpfc.app.experiments.sweep import sweep


def test_a_physics_sweep_on_a_generated_world_runs_every_method_and_is_keyed_by_plant(
    tmp_path: Path,
) -> None:
    path = str(generate_world("quadrotor", 4, tmp_path))
    name = load_scenario(path).name
    methods, grid = ["tpfc-active", "nmpc"], [0.05, 0.1]
    args = {"methods": methods, "grid": grid, "runs": 3, "workers": 2, "progress": False}
    store = sweep(path, **args, store_path=tmp_path / "p.sqlite", plant="physics")
    assert store.plant() == "physics" and store.noise() == "independent" and store.count() == 12
    rep = report(store, name, methods)
    assert rep.plant == "physics" and {(r.method, r.eps) for r in rep.table} == {
        (m, e) for m in methods for e in grid
    }
    N = load_scenario(path).problem.N
    for r in rep.table:
        s = r.summary
        assert s.solver_failures is not None and 0 <= s.solver_failure_rate <= 1
        if r.method == "nmpc":  # a solve every step (the first too where the world's x0 is not the plan's)
            assert N - 1 <= s.online_solves_mean <= N
        else:
            assert s.online_solves_mean == pytest.approx(s.replans_mean + s.solver_failures / s.runs)
    # the sweep's physics episodes are `mc --plant physics`'s: episode k draws the stream (0, k)
    mc = monte_carlo(path, "tpfc-active", eps=0.1, runs=3, plant="physics")
    stored = store.trajectories(name, "tpfc-active", 0.1)
    np.testing.assert_array_equal(stored, mc.episodes.x)
    assert mc.to_json()["plant"] == "physics"
    # resumed: nothing left to run; with the model plant: refused, naming the store and both plants
    again = sweep(path, **args, store_path=tmp_path / "p.sqlite", plant="physics")
    assert again.count() == 12
    with pytest.raises(ValueError, match=r"p\.sqlite: a sweep on the physics plant .* asks for model"):
        sweep(path, **args, store_path=tmp_path / "p.sqlite", noise="independent")
    with pytest.raises(ValueError, match="independent actuator noise"):
        sweep(path, **args, store_path=tmp_path / "q.sqlite", plant="physics", noise="antithetic")


def test_mc_and_bench_on_the_physics_plant_say_so_with_their_online_solves(tmp_path: Path) -> None:
    out = tpfc("mc", "quadrotor", "--plant", "physics", "--method", "nmpc", "--eps", "0.05", "--runs", "2",
               "--json", str(tmp_path / "mc.json"))  # fmt: skip
    assert out.returncode == 0, out.stderr
    mc = strict_load((tmp_path / "mc.json").read_text())
    assert isinstance(mc, dict) and mc["plant"] == "physics" and mc["online_solves_mean"] >= 59
    assert mc["solver_failures"] >= 0 and len(mc["solver_failure_rate_ci"]) == 2
    out = tpfc("bench", "quadrotor", "--plant", "physics", "--methods", "tpfc-active,nmpc", "--runs", "2",
               "--json", str(tmp_path / "b.json"))  # fmt: skip
    assert out.returncode == 0, out.stderr
    bench = json.loads((tmp_path / "b.json").read_text())
    assert bench["plant"] == "physics" and "2 physics episodes" in out.stdout
    rows = bench["methods"]
    assert rows["nmpc"]["online_solves_mean"] > 8 * rows["tpfc-active"]["online_solves_mean"]


@pytest.mark.slow
def test_the_car_on_physics_at_the_papers_noise_reaches_the_goal_and_replans_rarely(tmp_path: Path) -> None:
    """Issue 19's criteria: `mc car --plant physics --method tpfc-active --eps 0.25 --runs 20` and
    `sweep car --plant physics --methods tpfc-active,nmpc --eps 0.25,0.4 --runs 8`."""
    line = ["car", "--plant", "physics", "--method", "tpfc-active", "--eps", "0.25", "--runs", "20"]
    out = tpfc("mc", *line, "--json", str(tmp_path / "mc.json"))
    assert out.returncode == 0, out.stderr
    mc = json.loads((tmp_path / "mc.json").read_text())
    assert mc["goal_rate"] >= 0.9 and mc["collision_rate"] <= 0.1 and mc["plant"] == "physics"
    assert {"online_solves_mean", "solver_failures"} <= set(mc)
    line = ["car", "--plant", "physics", "--methods", "tpfc-active,nmpc", "--eps", "0.25,0.4", "--runs", "8"]
    out = tpfc("sweep", *line, "--store", str(tmp_path / "s.sqlite"), "--json", str(tmp_path / "s.json"))
    assert out.returncode == 0, out.stderr
    rep = json.loads((tmp_path / "s.json").read_text())
    rows = {(r["method"], r["eps"]): r for r in rep["table"]}
    assert set(rows) == {(m, e) for m in ("tpfc-active", "nmpc") for e in (0.25, 0.4)}
    for eps in (0.25, 0.4):
        ours, theirs = rows["tpfc-active", eps], rows["nmpc", eps]
        assert ours["solver_failures"] is not None and theirs["solver_failures"] is not None
        assert ours["online_solves_mean"] <= theirs["online_solves_mean"] / 8
    assert rep["plant"] == "physics" and "tpfc-active" in rep["episode_gap_slopes"]
