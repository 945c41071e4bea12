"""The notebook API, re-exported as `tpfc.*`: the same code paths as `tpfc plan`, `mc` and `run`.

import tpfc
sc = tpfc.load_scenario("car")                      # a bundled name or a TOML path
nominal = tpfc.plan(sc)                             # the NLP nominal and the decoupled gains
mc = tpfc.monte_carlo(sc, "tpfc-active", eps=0.05, runs=100)
run = tpfc.run_physics(sc, "tpfc-active", eps=0.1)  # one PyBullet episode in this process
"""

from __future__ import annotations

import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from tpfc.app.domain.initial_guess import Guess, reaches_goal, scenario_guess
from tpfc.app.domain.methods import planned_policy
from tpfc.app.domain.scenarios import Scenario, load_scenario
from tpfc.app.experiments.episode_run import EpisodeRun, NominalPath
from tpfc.app.experiments.outcomes import Episodes
from tpfc.app.experiments.runner import batch_json, run_episodes
from tpfc.app.experiments.summary import Summary, summary
from tpfc.app.plants import PLANTS, Plant
from tpfc.app.plants.model import ModelPlant
from tpfc.controllers.gains import VARIANTS, GainComputer, Gains, Variant
from tpfc.controllers.planner import Plan, Planner
from tpfc.controllers.policy import BatchPlant


@dataclass(frozen=True, kw_only=True)
class Nominal:
    """A scenario's planned nominal and its feedback gains, with what each step cost."""

    scenario: Scenario
    guess: Guess
    plan: Plan
    gains: Gains
    gain_time_s: float
    indefinite_nodes: dict[Variant, list[int]]  # per gain variant, where its S_t is not positive definite
    solver: str  # the `--solver` name (`plan.solver` is the backend that solved the nominal)

    @property
    def reaches_goal(self) -> bool:
        """Whether the nominal ends within the goal tolerance: Ipopt can succeed and still stop
        short of the goal when the horizon is too short for the manoeuvre (then report it)."""
        return reaches_goal(self.scenario.problem, self.plan.x)


@dataclass(frozen=True, kw_only=True)
class MonteCarlo:
    """Episodes of one method on the noisy model, with the `mc` summary (docs/commands.md)."""

    scenario: str
    method: str
    eps: float
    seed: int
    replan: bool
    summary: Summary
    episodes: Episodes
    nominal: Plan
    nominal_reaches_goal: bool
    wall_time_s: float

    def to_json(self) -> dict[str, object]:
        """The `mc` JSON."""
        out: dict[str, object] = {
            "scenario": self.scenario,
            "seed": self.seed,
            "replan": self.replan,
            "nominal_cost": self.nominal.cost,
            "nominal_reaches_goal": self.nominal_reaches_goal,
        }
        return out | batch_json(
            method=self.method,
            eps=self.eps,
            stats=self.summary,
            batch=self.episodes,
            wall_time_s=self.wall_time_s,
        )


def _scenario(scenario: Scenario | str) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def plan(scenario: Scenario | str, variant: Variant = "paper", solver: str | None = None) -> Nominal:
    """The nominal from the scenario's guess and its gains (`paper` or `active-set`), solved by
    `solver` (default: the scenario's `[solver]`); both variants' indefinite nodes are reported."""
    sc = _scenario(scenario)
    guess = scenario_guess(sc)
    planner = Planner(sc.problem, solver or sc.spec.solver.name)
    nominal = planner.solve(sc.problem.x0, guess=(guess.x, guess.u))
    computer = GainComputer(sc.problem)
    start = time.perf_counter()
    gains = computer.compute(nominal, variant)
    elapsed = time.perf_counter() - start
    every = {v: gains if v == variant else computer.compute(nominal, v) for v in VARIANTS}
    indefinite = {v: g.indefinite_nodes for v, g in every.items()}
    return Nominal(
        scenario=sc,
        guess=guess,
        plan=nominal,
        gains=gains,
        gain_time_s=elapsed,
        indefinite_nodes=indefinite,
        solver=planner.solver,
    )


def monte_carlo(
    scenario: Scenario | str,
    method: str,
    *,
    eps: float,
    runs: int,
    seed: int = 0,
    progress: bool = False,
    replan: bool = True,
) -> MonteCarlo:
    """`runs` episodes of `method` at noise ε on the model, all methods on the same draws per seed;
    `replan=False` keeps T-PFC and T-LQR on their own nominal (`methods.make_policy`)."""
    sc = _scenario(scenario)
    start = time.perf_counter()
    policy = planned_policy(sc, method, scenario_guess(sc), replan=replan)
    plant = ModelPlant(sc.problem, eps, seed)
    batch = run_episodes(sc.problem, policy, plant, range(runs), progress=progress)
    nominal = policy.nominal
    return MonteCarlo(
        scenario=sc.name,
        method=method,
        eps=eps,
        seed=seed,
        replan=replan,
        summary=summary(batch),
        episodes=batch,
        nominal=nominal,
        nominal_reaches_goal=reaches_goal(sc.problem, nominal.x),
        wall_time_s=time.perf_counter() - start,
    )


def run_episode(
    scenario: Scenario | str,
    method: str = "tpfc-active",
    *,
    plant: Plant = "physics",
    eps: float = 0.0,
    seed: int = 0,
    progress: bool = False,
    video: Path | None = None,
) -> EpisodeRun:
    """One closed-loop episode in this process, on the PyBullet world (`physics`) or the model;
    with `video` (.mp4 or .gif) the physics episode is filmed, one frame per control period."""
    sc = _scenario(scenario)
    if plant not in PLANTS:
        raise ValueError(f"plant: expected one of {', '.join(PLANTS)}, got {plant!r}")
    if video is not None and plant != "physics":
        raise ValueError("--video films the physics plant; the model plant has no world to show")
    start = time.perf_counter()
    policy = planned_policy(sc, method, scenario_guess(sc))
    with ExitStack() as stack:
        world: BatchPlant = ModelPlant(sc.problem, eps, seed)
        if plant == "physics":
            from tpfc.app.plants.physics import SinglePhysics  # PyBullet only when asked for

            world = physics = SinglePhysics(sc, eps, seed)
            if video is not None:
                from tpfc.app.graphics.video import FilmedPlant, VideoWriter

                writer = stack.enter_context(VideoWriter(video, fps=1.0 / sc.problem.model.dt))
                world = FilmedPlant(physics, physics.plant, writer)
        batch = run_episodes(sc.problem, policy, world, [0], progress=progress)
    nom = policy.nominal
    return EpisodeRun(
        scenario=sc,
        method=method,
        plant=plant,
        link="none",
        eps=eps,
        seed=seed,
        episode=batch,
        nominal=NominalPath(nom.x, nom.u, nom.cost),
        wall_time_s=time.perf_counter() - start,
    )


def run_physics(
    scenario: Scenario | str, method: str = "tpfc-active", eps: float = 0.0, seed: int = 0
) -> EpisodeRun:
    """One PyBullet episode of `method` with actuator noise ε (what `tpfc run --link none` does)."""
    return run_episode(scenario, method, plant="physics", eps=eps, seed=seed)
