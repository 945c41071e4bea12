"""The paper's experiments on the model: the nominals, Monte Carlo, Table I and the fingerprint.

Each function returns one `Experiment` record (`records.py`); the expected times were estimated on
the project's 2-core machine from small runs scaled up, and where the command first published
would not fit in about a quarter of an hour there it is shrunk and the record's `note` says how.
"""

from __future__ import annotations

from importlib import resources

from tpfc.app.reproduce.records import Column, Command, Experiment, Figure, Table, label

PAPER_SYSTEMS = ("car-paper", "trailers-paper", "quadrotor")
FINGERPRINT_METHODS = "tpfc-active,tpfc,tlqr,ilqg,nmpc"
# the fingerprints' solver tolerance: every nominal and NMPC solve, three orders below the planner's
# default, so that the smallest gaps stand clear of the solver's own error (the floor it measures)
TOL = "1e-11"
# how the fingerprints' grids were chosen, said on their pages
GRID_RULE = (
    "The ε grid is fixed in this record before a run and every ε of it is reported: none is dropped "
    "after the slopes are seen. A point whose gap lies within 10× of the numerical floor (the "
    "nominal's cost at the sweep's tolerance against a re-solve at a tighter one) is flagged "
    "(`within floor`), not removed. The quadrotor's grid spans the paper's small-noise range; the "
    "grids of car-paper and trailers-paper were lowered in an earlier session, after larger grids "
    "had shown a spread of the state separation (90th percentile over median) far above its "
    "small-noise value — a regime check, not a slope — and are kept as they were then."
)
TABLE1_METHODS = "tpfc,tpfc-active,tlqr,ilqg,nmpc,nmpc-primal,nmpc-rti"
METHOD, SCENARIO = label("method"), label("scenario")


def bundled_scenarios() -> list[str]:
    """The bundled scenario names (`tpfc scenarios`), without loading a scenario."""
    folder = resources.files("tpfc.assets") / "scenarios"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))


def nominals() -> Experiment:
    scenarios = bundled_scenarios()
    return Experiment(
        name="nominals",
        title="Nominals: one plan of every bundled scenario",
        commands=tuple(
            Command(
                ("plan", s, "--json", "{json}", "--plot", f"{{out}}/{s}.png"),
                key=s,
                omit=("x", "u", "K", "G0"),
            )
            for s in scenarios
        ),
        minutes=0.5,
        summary="The optimal nominal of each bundled scenario, planned once by `tpfc plan` with its "
        "scenario's default solver: its cost, the solver's iterations and time, the initial guess's "
        "time and whether the plan ends inside the goal tolerance. Times are one run's on a shared "
        "machine and vary from run to run; costs and iterations do not.",
        tables=(
            Table(
                "*",
                (
                    SCENARIO,
                    Column("solver", "solver", ""),
                    Column("status", "status", ""),
                    Column("cost", "cost", ".6g"),
                    Column("iterations", "iterations", "d"),
                    Column("solve s", "solve_time_s", ".3f"),
                    Column("guess s", "guess_time_s", ".3f"),
                    Column("guess / solve", "guess_time_s/solve_time_s", ".2f"),
                    Column("gains ms", "gain_time_s", ".1f*1e3"),
                    Column("reaches goal", "reaches_goal", ""),
                    Column("off goal m", "goal_distance_m", ".3f"),
                ),
            ),
        ),
        figures=tuple(Figure(f"{s}.png", f"{s}: the nominal") for s in PAPER_SYSTEMS if s in scenarios),
        note="One plan per scenario (the first published table gave the median of three runs).",
    )


def monte_carlo() -> Experiment:
    return Experiment(
        name="mc-car-paper",
        title="Monte Carlo on the model: car-paper at ε = 0.05",
        commands=tuple(
            Command(
                ("mc", "car-paper", "--method", m, "--eps", "0.05", "--runs", "100", "--json", "{json}")
                + (("--plot", "{out}/mc-tpfc-active.png") if m == "tpfc-active" else ()),
                key=m,
            )
            for m in ("tpfc", "tpfc-active")
        ),
        minutes=0.5,
        summary="100 episodes of the paper's T-PFC (`tpfc`) and of the active-set variant "
        "(`tpfc-active`) with replanning on the noisy car model, the same seed for both. Median cost "
        "with its bootstrap interval, the mean over the finite costs with its standard deviation, the "
        "10 % trimmed mean, rates with Wilson intervals.",
        tables=(
            Table(
                "*",
                (
                    METHOD,
                    Column("median [95 %]", "cost_median", ".0f", ci="cost_median_ci"),
                    Column("mean", "cost_mean", ".0f"),
                    Column("std", "cost_std", ".0f"),
                    Column("trimmed mean", "cost_trimmed_mean", ".0f"),
                    Column("collision rate", "collision_rate", ".3f", ci="collision_rate_ci"),
                    Column("goal rate", "goal_rate", ".3f", ci="goal_rate_ci"),
                    Column("diverged rate", "diverged_rate", ".3f", ci="diverged_rate_ci"),
                    Column("replans / episode", "replans_mean", ".2f"),
                    Column("wall s", "wall_time_s", ".1f"),
                ),
            ),
        ),
        figures=(Figure("mc-tpfc-active.png", "tpfc-active: the nominal and 100 closed-loop paths"),),
    )


def table1(scenario: str, minutes: float) -> Experiment:
    per_step = "ms a step"
    return Experiment(
        name=f"table1-{scenario}",
        title=f"Table I on {scenario}: where the time goes",
        commands=(
            Command(("bench", scenario, "--methods", TABLE1_METHODS, "--runs", "20", "--json", "{json}")),
        ),
        minutes=minutes,
        summary="The paper's Table I measure per method at ε = 0.05 with replanning: total = plan + "
        "gains + one episode's online time; the online time per step of that episode, and with the "
        "online solves of 20 Monte Carlo episodes averaged in (what a vehicle's step costs on the "
        "average); the mean replan (for NMPC its step) and its solver iterations; the median cost of "
        "the 20 episodes, and its ratio to NMPC's on the same noise with the paired bootstrap interval.",
        tables=(
            Table(
                "methods.*",
                (
                    METHOD,
                    Column("total s", "total_s", ".3f"),
                    Column("plan s", "plan_s", ".3f"),
                    Column("gains ms", "gain_s", ".1f*1e3"),
                    Column(f"online {per_step} (episode 0)", "online_per_step_s", ".4f*1e3"),
                    Column(f"+ replans {per_step}", "online_per_step_replans_s", ".4f*1e3"),
                    Column("replan ms", "replan_mean_s", ".1f*1e3"),
                    Column("iterations / replan", "replan_iterations_mean", ".1f"),
                    Column("replans / episode", "replans_mean", ".2f"),
                    Column("median cost [95 %]", "cost_median", ".6g", ci="cost_median_ci"),
                    Column("median / NMPC [95 %]", "median_ratio", ".4f", ci="median_ratio_ci"),
                ),
            ),
            Table(
                "",
                (
                    Column("NMPC / T-PFC total", "nmpc_over_tpfc_total", ".1f"),
                    Column("online per step, episode 0", "nmpc_over_tpfc_online", ".0f"),
                    Column("online per step, replans averaged in", "nmpc_over_tpfc_online_replans", ".0f"),
                ),
                "NMPC's time over the paper's T-PFC's (`tpfc`).",
            ),
        ),
    )


def fingerprint(scenario: str, *, eps: str, runs: int, minutes: float, note: str) -> Experiment:
    name = f"fingerprint-{scenario}"
    grid = ("--methods", FINGERPRINT_METHODS, "--eps", eps, "--runs", str(runs), "--no-replan", "--tol", TOL)
    files = ("--store", f"{{out}}/{name}.sqlite", "--json", "{json}", "--plots", "{out}/plots")
    argv = ("sweep", scenario, *grid, *files)
    figures = [Figure(f"plots/{scenario}-fingerprint.png", "the fingerprint in the costs and in the states")]
    figures.append(Figure(f"plots/{scenario}-cost.png", "median cost against ε (band: 95 % bootstrap)"))
    if scenario == "quadrotor":
        figures.append(Figure(f"plots/{scenario}-controls.png", "nominal and averaged closed-loop controls"))
    return Experiment(
        name=name,
        title=f"The theory's fingerprint on {scenario}",
        commands=(Command(argv),),
        minutes=minutes,
        summary="Each linear feedback about its own nominal, never replanned, against NMPC's re-solve "
        "at every step, on the same antithetic noise. In the costs: |mean paired J − J_NMPC| over the "
        "clean episodes and its log-log slope over the grid with a 95 % bootstrap interval over "
        "antithetic pairs (the paper claims 3 for T-PFC, 2 for T-LQR and iLQG; a law exact to first "
        "order gives 4 on the average, the ε³ term being odd in the noise). In the states: the median "
        "over paired episodes of max_t ‖x_t − x_t^NMPC‖∞ and its slope (theory: 2 for T-PFC, 1 for a "
        "law whose gain is wrong at first order), with the spread (90th percentile over median). Per "
        "episode: the median over paired episodes of |J − J_NMPC| and its slope (theory: 3 for T-PFC, "
        "whose leading error term is odd in the noise, 2 for a law whose gain is wrong at first "
        "order); episodes where an NMPC solve failed are left out and counted. Every solve at "
        f"tolerance {TOL}. " + GRID_RULE,
        tables=(
            Table(
                "slopes.*",
                (
                    METHOD,
                    Column("cost slope [95 %]", "slope", ".2f", ci="ci"),
                    Column("paper", "/paper_claim_slope.$0", ".1f"),
                    Column("clean episodes per ε", "clean_episodes", "d"),
                ),
                "The fingerprint in the costs.",
            ),
            Table(
                "episode_gap_slopes.*",
                (
                    METHOD,
                    Column("per-episode slope [95 %]", "slope", ".2f", ci="ci"),
                    Column("theory", "/theory_episode_gap_slope.$0", ".1f"),
                    Column("paired episodes", "episodes", "d"),
                    Column("NMPC failed, left out", "reference_failed_excluded", "d"),
                ),
                "The fingerprint per episode: the median of |J − J_NMPC| over paired episodes.",
            ),
            Table(
                "episode_gap_slopes.*",
                (METHOD, Column("ε = {}", "median_abs_gap", ".3g", each="eps")),
                "The median per-episode |J − J_NMPC| per ε.",
            ),
            Table(
                "episode_gap_slopes.*",
                (METHOD, Column("ε = {}", "within_floor", "", each="eps")),
                "Within 10× of the numerical floor, per ε.",
            ),
            Table(
                "",
                (
                    Column("tolerance", "floor.tol", "g"),
                    Column("tighter", "floor.tight_tol", "g"),
                    Column("nominal's |ΔJ| (the floor)", "floor.resolve", ".3g"),
                ),
                "The sweep's numerical floor.",
            ),
            Table(
                "separation.*",
                (
                    METHOD,
                    Column("state slope [95 %]", "slope", ".2f", ci="ci"),
                    Column("theory", "/theory_separation_slope.$0", ".1f"),
                    Column("spread per ε", "spread", ".2g"),
                    Column("paired episodes", "episodes", "d"),
                ),
                "The fingerprint in the states.",
            ),
            Table(
                "slopes.*",
                (METHOD, Column("ε = {}", "gap", ".3g", each="eps")),
                "The mean paired gap to NMPC's cost per ε.",
            ),
            Table(
                "table.*",
                (
                    Column("method", "method", ""),
                    Column("ε", "eps", "g"),
                    Column("runs", "runs", "d"),
                    Column("median cost [95 %]", "cost_median", ".6g", ci="cost_median_ci"),
                    Column("median / NMPC [95 %]", "median_ratio", ".4f", ci="median_ratio_ci"),
                    Column("collision rate", "collision_rate", ".3f", ci="collision_rate_ci"),
                    Column("goal rate", "goal_rate", ".3f", ci="goal_rate_ci"),
                    Column("diverged rate", "diverged_rate", ".3f"),
                    Column("solver failures", "solver_failures", "d"),
                ),
                "Every method at every ε.",
            ),
            Table(
                "throughput.*",
                (
                    METHOD,
                    Column("timed episodes", "episodes", "d"),
                    Column("worker s", "worker_s", ".1f"),
                    Column("episodes per worker-second", "episodes_per_s", ".3g"),
                ),
                "Sweep throughput.",
            ),
        ),
        figures=tuple(figures),
        note=note,
    )
