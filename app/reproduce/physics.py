"""The paper's experiments in the physics engine: Fig. 1(b), the cost against ε, Figs. 2–5.

On the PyBullet worlds of the bundled `car` and `trailers` (mesh obstacles, the physics plant's
actuator noise ε·σ, friction and drag), every method on the same noise streams. The ε grid is
fixed here, before any run: from 0.05 to 0.5, the paper's largest noise (actuator noise of half
the saturation norm), so that the pages report the goal rate at every ε and a reader sees where
T-PFC stops reaching the goal, not a grid cut where the results looked best. NMPC runs fewer
episodes per ε than the others, since a physics episode of it is one Ipopt solve per step; its
solves per episode are one per step by construction, and its episodes show it.

One store per system holds every method: a first sweep runs the methods that solve little or
nothing online at `RUNS` episodes per ε, a second adds NMPC's `NMPC_RUNS` and reports every
method over those first episodes, paired with NMPC's, and draws the figures over every stored
episode (`sweep --plot-stored`).
"""

from __future__ import annotations

from tpfc.app.reproduce.records import Column, Command, Experiment, Figure, Table, label

PHYSICS_SYSTEMS = ("car", "trailers")
GRID = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5)  # fixed in advance: the pages say so
RUNS = 50  # episodes per ε of every method but NMPC
NMPC_RUNS = 10
FEW_SOLVES = ("tpfc", "tpfc-active", "tlqr", "ilqg")  # what they solve online: replans, or nothing
REPLANNING = ("tpfc", "tpfc-active", "tlqr")
PATHS_EPS, PATHS_RUNS, PATHS_METHOD = 0.25, 100, "tpfc-active"
METHOD = label("method")


def eps_text(eps: float) -> str:
    """ε as the commands and the paths into the results write it."""
    return f"{eps:g}"


def solves_ratio(method: str, eps: float) -> str:
    """The path in a physics sweep's result of NMPC's mean solves per episode over the method's."""
    e = eps_text(eps)
    nmpc = f"nmpc.table[method=nmpc,eps={e}].online_solves_mean"
    return f"{nmpc}/sweep.table[method={method},eps={e}].online_solves_mean"


def _columns(*extra: Column) -> tuple[Column, ...]:
    """A sweep table's columns: solves, rates and the median cost per method and ε."""
    return (
        Column("method", "method", ""),
        Column("ε", "eps", "g"),
        Column("runs", "runs", "d"),
        Column("solves / episode [95 %]", "online_solves_mean", ".3g", ci="online_solves_mean_ci"),
        Column("replans / episode", "replans_mean", ".2f"),
        Column("failed solves", "solver_failures", "d"),
        Column("goal rate", "goal_rate", ".2f", ci="goal_rate_ci"),
        Column("collision rate", "collision_rate", ".2f", ci="collision_rate_ci"),
        Column("median cost [95 %]", "cost_median", ".6g", ci="cost_median_ci"),
        *extra,
    )


def physics_sweep(scenario: str, *, minutes: float) -> Experiment:
    name = f"physics-{scenario}"
    common = ("--plant", "physics", "--eps", ",".join(eps_text(e) for e in GRID))
    store = ("--store", f"{{out}}/{name}.sqlite", "--json", "{json}")
    every = ",".join((*FEW_SOLVES, "nmpc"))
    many = ("sweep", scenario, "--methods", ",".join(FEW_SOLVES), *common, "--runs", str(RUNS), *store)
    nmpc = ("sweep", scenario, "--methods", every, *common, "--runs", str(NMPC_RUNS), *store)
    figures = ("--plots", "{out}/plots", "--plot-stored")
    grid = ", ".join(eps_text(e) for e in GRID)
    to_nmpc = Column("median / NMPC [95 %]", "median_ratio", ".4f", ci="median_ratio_ci")
    return Experiment(
        name=name,
        title=f"Physics: {scenario}, solves online and cost against ε (Fig. 1(b))",
        commands=(Command(many, key="sweep"), Command(nmpc + figures, key="nmpc")),
        minutes=minutes,
        summary=f"The `{scenario}` world in PyBullet (mesh obstacles; the physics plant's actuator "
        f"noise ε·σ, friction and drag) at ε = {grid}: a grid fixed before any run and kept whatever "
        "the results, with the goal rate at every ε, so that where T-PFC stops reaching the goal shows. "
        f"{RUNS} episodes per ε of `tpfc` (the paper's gains), `tpfc-active`, `tlqr` and `ilqg`, "
        f"{NMPC_RUNS} of `nmpc`: an NMPC episode is one Ipopt solve per step, seconds of CPU where the "
        "others take a fraction of one, and its solves per episode are one a step by construction, which "
        f"its {NMPC_RUNS} episodes show. Every method draws the same noise streams. Solves: the NLP "
        "solves a method made online — T-PFC's and T-LQR's replans (a failed replan is a solve, not a "
        "replan), NMPC's step solves, none for iLQG — as the mean per episode with its 95 % "
        "percentile-bootstrap interval; failed: any status but success. Rates with Wilson 95 % "
        "intervals; the median cost with its 95 % bootstrap interval, a diverged episode ranking worst.",
        tables=(
            Table(
                "sweep.throughput.*",
                (METHOD, *(Column(f"ε = {eps_text(e)}", f"/{solves_ratio('$0', e)}", ".1f") for e in GRID)),
                "NMPC's mean solves per episode over each method's (Fig. 1(b); the paper's claim: eight "
                "times or more for ε > 0.25); — where the method solved nothing online.",
            ),
            Table("sweep.table.*", _columns(), f"Every method but NMPC, {RUNS} episodes per ε."),
            Table(
                "nmpc.table.*",
                _columns(to_nmpc),
                f"NMPC's {NMPC_RUNS} episodes per ε beside the first {NMPC_RUNS} of every other method, "
                "on the same noise: the ratio of medians to NMPC's with its paired bootstrap interval.",
            ),
        ),
        figures=(
            Figure(
                f"plots/{scenario}-solves.png",
                "online solves per episode against ε, and the goal rate (the paper's Fig. 1(b))",
            ),
            Figure(f"plots/{scenario}-cost.png", "median cost against ε (band: 95 % bootstrap)"),
        ),
        note=f"The paper's Fig. 1(b) ran 100 episodes per ε; here {RUNS} ({NMPC_RUNS} for NMPC), to fit "
        "the physics experiments in about a quarter of an hour on 2 cores.",
    )


def physics_paths(*, minutes: float) -> Experiment:
    eps = eps_text(PATHS_EPS)
    return Experiment(
        name="physics-paths",
        title=f"Physics: {PATHS_RUNS} paths at ε = {eps} over the world (Figs. 2–5)",
        commands=tuple(
            Command(
                ("mc", s, "--plant", "physics", "--method", PATHS_METHOD, "--eps", eps)
                + ("--runs", str(PATHS_RUNS), "--json", "{json}", "--plot", f"{{out}}/{s}.png"),
                key=s,
            )
            for s in PHYSICS_SYSTEMS
        ),
        minutes=minutes,
        summary=f"{PATHS_RUNS} PyBullet episodes of the active-set T-PFC (`{PATHS_METHOD}`) with "
        f"replanning at ε = {eps} (actuator noise of a quarter of the saturation norm, the paper's "
        "Figs. 2–5), on the car and the car with two trailers: the nominal and every closed-loop path "
        "over the obstacles, and the controls (nominal and the mean over episodes). Median cost with "
        "its 95 % bootstrap interval, rates with Wilson 95 % intervals, solves per episode as the mean "
        "with its bootstrap interval.",
        tables=(
            Table(
                "*",
                (
                    label("scenario"),
                    Column("runs", "runs", "d"),
                    Column("goal rate", "goal_rate", ".2f", ci="goal_rate_ci"),
                    Column("collision rate", "collision_rate", ".2f", ci="collision_rate_ci"),
                    Column("replans / episode", "replans_mean", ".2f"),
                    Column(
                        "solves / episode [95 %]", "online_solves_mean", ".3g", ci="online_solves_mean_ci"
                    ),
                    Column("failed solves", "solver_failures", "d"),
                    Column("median cost [95 %]", "cost_median", ".6g", ci="cost_median_ci"),
                    Column("nominal cost", "nominal_cost", ".6g"),
                    Column("wall s", "wall_time_s", ".1f"),
                ),
            ),
        ),
        figures=tuple(
            Figure(f"{s}.png", f"{s}: the nominal and {PATHS_RUNS} closed-loop paths at ε = {eps}")
            for s in PHYSICS_SYSTEMS
        ),
    )
