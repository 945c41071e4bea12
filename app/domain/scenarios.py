"""Scenario files: TOML in, a validated `Scenario` and the controllers' `Problem` out.

Every error names the file, the field and what was expected; unknown keys are errors, so a
misspelt weight never silently falls back to a default.
"""

from __future__ import annotations

import tomllib
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from tpfc.app.domain.limits import LIMITS
from tpfc.app.domain.vehicles import MODELS, vehicle_kind
from tpfc.controllers.backends import DEFAULT_SOLVER, SOLVERS
from tpfc.controllers.costs import Barrier, Cost, StateLimit, periodic_states, point_behind
from tpfc.controllers.ellipsoids import ConvexBody, Ellipsoid, hull_points, mvee
from tpfc.controllers.models import Model
from tpfc.controllers.problem import Problem

Vector = list[float]
Weight = list[float] | list[list[float]]  # a diagonal, or a full matrix
Positive = Annotated[float, Field(gt=0)]


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names file and field."""


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ModelSection(Strict):
    name: str
    dt: Positive
    params: dict[str, float] = {}


class ProblemSection(Strict):
    N: Annotated[int, Field(ge=2)]
    x0: Vector
    goal: Vector
    goal_tolerance: Positive = 0.2
    u_lower: Vector
    u_upper: Vector


class CostSection(Strict):
    W_x: Weight
    W_u: Weight
    W_f: Weight
    # states whose goal error is wrapped (the chord 2 sin(Δ/2)); default: every state the model is
    # 2π-periodic in (headings, steering and Euler angles); [] keeps the plain quadratic
    wrap: list[str] | None = None


class PointSection(Strict):
    """A guarded point of the scenario's own, `behind` metres behind point `of` along the heading
    state `heading` (planar models): the authors' trailer barriers guard such points."""

    name: str
    of: str
    heading: str
    behind: float


class ObstacleSection(Strict):
    """Either a mesh (its MVEE is the barrier) or an explicit ellipsoid (center, E)."""

    mesh: str | None = None
    center: Vector | None = None
    E: list[list[float]] | None = None
    rho: Positive
    gamma: Positive = 1.0
    margin: Annotated[float, Field(ge=0)] = 0.0  # metres added to every semi-axis of the barrier
    points: list[str] | None = None  # model points it guards; default all
    collision_mesh: str | None = None  # solid for collision checks (default: mesh, else E)

    @model_validator(mode="after")
    def _one_geometry(self) -> ObstacleSection:
        if (self.mesh is None) == (self.center is None or self.E is None):
            raise ValueError("give either `mesh` or both `center` and `E`")
        return self


class StateLimitSection(Strict):
    """A soft limit on one named state (for example the steering angle phi)."""

    state: str
    lower: float
    upper: float
    rho: Positive = 20.0
    gamma: Positive = 1.0


class TLQRSection(Strict):
    """T-LQR's own weights, tuned apart from the nominal's cost (diagonals or full matrices)."""

    Q: Weight
    Q_f: Weight
    R: Weight


class ILQGSection(Strict):
    max_iter: Annotated[int, Field(ge=1)] = 500


class ReplanSection(Strict):
    threshold: Positive = 0.1  # cost fraction, see controllers.replanning
    min_interval: Annotated[int, Field(ge=1)] = 5  # steps between two replans of an episode

    @field_validator("threshold")
    @classmethod
    def _in_limits(cls, value: float) -> float:
        """The range TPFC_REPLAN_THR allows over MAVLink: one table for every door (app.limits)."""
        why = LIMITS["replan_threshold"].problem(value)
        if why is not None:
            raise ValueError(why)
        return value


class GuessSection(Strict):
    """The guess (controllers.guess): the cost-field path's grid, multi-start, the fallback RRT."""

    cells: Annotated[int, Field(ge=20, le=1000)] = 100  # path grid cells along the box's longer side
    starts: Annotated[int, Field(ge=1)] = 1  # candidates Ipopt judges; the cheapest reaching the goal wins
    max_barrier: Positive = 1.0  # the RRT keeps every barrier term at most this (1: outside, Γ = 1)
    seed: int = 0  # the RRT's first seed
    max_nodes: Annotated[int, Field(ge=10)] = 2000  # the RRT's node budget (five draws per node)
    reverse: bool = False  # let the RRT reverse from its first try (else only once forward fails)


class SolverSection(Strict):
    """The planner's NLP backend (controllers.backends): `ipopt` is the reference; the default is
    the one benchmarks/solvers.py picked. `tpfc … --solver S` overrides it (`with_solver`)."""

    name: str = DEFAULT_SOLVER

    @field_validator("name")
    @classmethod
    def _offered(cls, name: str) -> str:
        if name not in SOLVERS:
            raise ValueError(f"expected one of {', '.join(SOLVERS)}, got {name!r}")
        return name


class ScenarioFile(Strict):
    name: str
    description: str = ""
    model: ModelSection
    problem: ProblemSection
    cost: CostSection
    points: list[PointSection] = []
    obstacles: list[ObstacleSection] = []
    state_limits: list[StateLimitSection] = []
    replan: ReplanSection = ReplanSection()
    tlqr: TLQRSection | None = None
    ilqg: ILQGSection = ILQGSection()
    guess: GuessSection = GuessSection()
    solver: SolverSection = SolverSection()


def _matrix(value: Weight, n: int, where: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 1 and a.shape == (n,):
        return np.diag(a)
    if a.shape == (n, n):
        if not np.allclose(a, a.T):
            raise ValueError(f"{where}: expected a symmetric matrix")
        return a
    raise ValueError(f"{where}: expected {n} diagonal entries or a {n}×{n} matrix, got shape {a.shape}")


class Scenario:
    """A validated scenario: the parsed file plus everything built from it."""

    def __init__(self, spec: ScenarioFile, path: Path) -> None:
        self.spec, self.path = spec, path

    @property
    def name(self) -> str:
        return self.spec.name

    @cached_property
    def problem(self) -> Problem:
        try:
            return self._build()
        except ValueError as err:
            raise ScenarioError(f"{self.path}: {err}") from err

    def tlqr_weights(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Q, Q_f, R) of the [tlqr] section."""
        t, n, m = self.spec.tlqr, self.problem.model.nx, self.problem.model.nu
        if t is None:
            raise ScenarioError(f"{self.path}: method tlqr needs a [tlqr] section with Q, Q_f and R")
        try:
            return _matrix(t.Q, n, "tlqr.Q"), _matrix(t.Q_f, n, "tlqr.Q_f"), _matrix(t.R, m, "tlqr.R")
        except ValueError as err:
            raise ScenarioError(f"{self.path}: {err}") from err

    def _build(self) -> Problem:
        s = self.spec
        if s.model.name not in MODELS:
            raise ValueError(f"model.name: expected one of {sorted(MODELS)}, got {s.model.name!r}")
        builder = vehicle_kind(s.model.name).builder()
        allowed = builder.params
        unknown = set(s.model.params) - allowed
        if unknown:
            raise ValueError(f"model.params: unknown {sorted(unknown)}; expected some of {sorted(allowed)}")
        model = _with_points(builder.build(s.model.dt, **s.model.params), s.points)
        n, m = model.nx, model.nu
        for field, value, size in (
            ("problem.x0", s.problem.x0, n),
            ("problem.goal", s.problem.goal, n),
            ("problem.u_lower", s.problem.u_lower, m),
            ("problem.u_upper", s.problem.u_upper, m),
        ):
            if len(value) != size:
                raise ValueError(f"{field}: expected {size} values for model {model.name}, got {len(value)}")
        lo, hi = np.array(s.problem.u_lower), np.array(s.problem.u_upper)
        if np.any(lo >= hi):
            raise ValueError(f"problem.u_lower: must be below u_upper, got {lo} and {hi}")
        wrapped = _wrapped_states(model, s.cost.wrap, np.array(s.problem.x0), np.array(s.problem.goal))
        cost = Cost(
            goal=np.array(s.problem.goal, dtype=float),
            W_x=_matrix(s.cost.W_x, n, "cost.W_x"),
            W_u=_matrix(s.cost.W_u, m, "cost.W_u"),
            W_f=_matrix(s.cost.W_f, n, "cost.W_f"),
            barriers=tuple(b for i, o in enumerate(s.obstacles) for b in self._barriers(i, o, model)),
            limits=tuple(self._limit(i, lim, model) for i, lim in enumerate(s.state_limits)),
            wrapped=wrapped,
        )
        problem = Problem(
            model, cost, s.problem.N, np.array(s.problem.x0, dtype=float), lo, hi, s.problem.goal_tolerance
        )
        for field, state in (("problem.x0", problem.x0), ("problem.goal", cost.goal)):
            if problem.collisions(state[None])[0]:
                raise ValueError(f"{field}: lies inside an obstacle, so the problem is infeasible")
        return problem

    @staticmethod
    def _limit(i: int, lim: StateLimitSection, model: Model) -> StateLimit:
        where = f"state_limits[{i}]"
        if lim.state not in model.state_names:
            raise ValueError(f"{where}.state: expected one of {list(model.state_names)}, got {lim.state!r}")
        if lim.lower >= lim.upper:
            raise ValueError(f"{where}.lower: must be below upper, got {lim.lower} and {lim.upper}")
        return StateLimit(model.state_names.index(lim.state), lim.lower, lim.upper, lim.rho, lim.gamma)

    def _resolve(self, rel: str, field: str) -> Path:
        path = (self.path.parent / rel).resolve()
        if not path.is_file():
            raise ValueError(f"{field}: mesh file {path} does not exist")
        return path

    def _barriers(self, i: int, o: ObstacleSection, model: Model) -> list[Barrier]:
        where, dim = f"obstacles[{i}]", model.point_dim
        body = None
        if o.mesh is not None:
            hull = hull_points(self._resolve(o.mesh, f"{where}.mesh"), dim)
            ell, body = mvee(hull), ConvexBody.of_points(hull)
        else:
            center, E = np.array(o.center, dtype=float), np.array(o.E, dtype=float)
            if center.shape != (dim,) or E.shape != (dim, dim):
                raise ValueError(f"{where}: expected a {dim}-D center and a {dim}×{dim} E")
            if np.any(np.linalg.eigvalsh(0.5 * (E + E.T)) <= 0):
                raise ValueError(f"{where}.E: expected a positive definite matrix")
            ell = Ellipsoid(center, E)
        if o.collision_mesh is not None:
            body = ConvexBody.of_points(
                hull_points(self._resolve(o.collision_mesh, f"{where}.collision_mesh"), dim)
            )
        ell = ell.inflated(o.margin)
        names = o.points if o.points is not None else list(model.points)
        bad = set(names) - set(model.points)
        if bad:
            raise ValueError(f"{where}.points: unknown {sorted(bad)}; model has {list(model.points)}")
        return [Barrier(ell, o.rho, o.gamma, p, body) for p in names]

    def summary_meshes(self) -> list[Path]:
        """The obstacle meshes of this scenario (for plots and the physics world)."""
        out = []
        for o in self.spec.obstacles:
            rel = o.mesh or o.collision_mesh
            if rel is not None:
                out.append((self.path.parent / rel).resolve())
        return out


def _with_points(model: Model, points: list[PointSection]) -> Model:
    """The model with the scenario's own guarded points added after its own."""
    for i, p in enumerate(points):
        where, taken = f"points[{i}]", list(model.points)
        if model.point_dim != 2:
            raise ValueError(f"{where}: points behind a heading need a planar model, not {model.name}")
        if p.name in taken:
            raise ValueError(f"{where}.name: {p.name!r} is taken; model points are {taken}")
        if p.of not in taken:
            raise ValueError(f"{where}.of: expected one of {taken}, got {p.of!r}")
        if p.heading not in model.state_names:
            raise ValueError(f"{where}.heading: expected one of {list(model.state_names)}, got {p.heading!r}")
        model = point_behind(model, p.name, p.of, p.heading, p.behind)
    return model


def _wrapped_states(
    model: Model, wrap: list[str] | None, x0: np.ndarray, goal: np.ndarray
) -> tuple[int, ...]:
    """Indices of `cost.wrap` (default: the periodic states). An unwrapped periodic state whose goal
    is more than π from x0 is refused: the plain quadratic would make the nominal wind to it."""
    periodic = periodic_states(model)
    if wrap is None:
        return periodic
    bad = set(wrap) - set(model.state_names)
    if bad:
        raise ValueError(f"cost.wrap: unknown {sorted(bad)}; expected some of {list(model.state_names)}")
    wrapped = tuple(i for i, name in enumerate(model.state_names) if name in wrap)
    for i in set(periodic) - set(wrapped):
        if abs(goal[i] - x0[i]) > np.pi:
            name = model.state_names[i]
            raise ValueError(
                f"problem.goal: {name} = {goal[i]:g} is more than π from x0's {x0[i]:g} and cost.wrap "
                f"does not list {name!r}, so the quadratic cost would make the nominal turn the long "
                f"way; write it within (x0 − π, x0 + π] or wrap it"
            )
    return wrapped


def bundled_dir() -> Path:
    return Path(str(resources.files("tpfc.assets") / "scenarios"))


def bundled_names() -> list[str]:
    return sorted(p.stem for p in bundled_dir().glob("*.toml"))


def load_scenario(name_or_path: str) -> Scenario:
    """Load a bundled scenario by name or any TOML file by path, and validate it fully."""
    path = Path(name_or_path)
    if not path.suffix:
        path = bundled_dir() / f"{name_or_path}.toml"
        if not path.is_file():
            raise ScenarioError(f"unknown scenario {name_or_path!r}; bundled: {', '.join(bundled_names())}")
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: not valid TOML: {err}") from err
    try:
        spec = ScenarioFile.model_validate(raw)
    except ValidationError as err:
        lines = [f"{'.'.join(str(p) for p in e['loc']) or '(top)'}: {e['msg']}" for e in err.errors()]
        raise ScenarioError(f"{path}: " + "; ".join(lines)) from err
    scenario = Scenario(spec, path)
    _ = scenario.problem
    return scenario


def with_solver(sc: Scenario, solver: str) -> Scenario:
    """The scenario planned by another backend (what `--solver` sets); an unknown name is an error
    naming those offered."""
    try:
        section = SolverSection(name=solver)
    except ValidationError as err:
        raise ScenarioError(f"solver: {err.errors()[0]['msg']}") from err
    out = Scenario(sc.spec.model_copy(update={"solver": section}), sc.path)
    out.__dict__["problem"] = sc.problem  # the backend does not change the problem: no rebuild
    return out


def with_overrides(
    sc: Scenario,
    goal: np.ndarray | None = None,
    u_lower: np.ndarray | None = None,
    u_upper: np.ndarray | None = None,
    replan_threshold: float | None = None,
) -> Scenario:
    """The scenario with a new goal, control bounds or replan threshold (what a MAVLink mission
    and parameters change), validated as a file would be."""
    problem: dict[str, Any] = {}
    for key, value in (("goal", goal), ("u_lower", u_lower), ("u_upper", u_upper)):
        if value is not None:
            problem[key] = [float(v) for v in value]
    update: dict[str, Any] = {"problem": sc.spec.problem.model_copy(update=problem)}
    if replan_threshold is not None:
        update["replan"] = sc.spec.replan.model_copy(update={"threshold": float(replan_threshold)})
    out = Scenario(sc.spec.model_copy(update=update), sc.path)
    _ = out.problem
    return out
