"""Replans that take over a fixed number of steps after their trigger, solved in the loop's thread
or on a worker beside it (`controllers.takeover`, `app.runtime.replan_worker`).

With the default take-over of 0 the closed loop is the synchronous one this project published: a
replan is solved from the measured state at its trigger step and its nominal drives that very step.
That is asserted on every machine. `tests/data/replans_synchronous.npz` holds closed-loop
trajectories recorded with the code before take-overs existed (commit 88adff4; `python -m
tests.test_async_replans` records them again); they come out bit for bit on a machine whose
floating point rounds as the recording one did — which the steps before each episode's first
replan tell. Elsewhere (another CPU's vector kernels in the linear algebra, libm's variants) the
nominal differs in its last bits, a replan's solve can amplify that to 1e-5 and a replan pushed
into a barrier to a different path, so no recorded trajectory is a reference there.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import planned, scenario, tpfc
from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import make_policy
from tpfc.app.domain.scenario_file import ReplanSection
from tpfc.app.domain.scenarios import Scenario
from tpfc.app.experiments.outcomes import Episodes
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.plants.model import ModelPlant
from tpfc.app.runtime.replan_worker import ReplanWorker, beside_the_loop
from tpfc.controllers.replanning import Replanning
from tpfc.controllers.takeover import Inline
from tpfc.controllers.warmstart import ahead

REFERENCE = Path(__file__).parent / "data" / "replans_synchronous.npz"
EPS, EPISODES = 0.1, (0, 1, 2)  # replans happen in most of these episodes (asserted)
METHODS = ("tpfc", "tpfc-active", "tlqr")


def episodes(policy: Replanning, take_over: int | None = None) -> Episodes:
    if take_over is not None:
        policy.rule = dataclasses.replace(policy.rule, take_over=take_over)
    return run_episodes(policy.problem, policy, ModelPlant(policy.problem, EPS, 0), EPISODES)


def synchronous_trajectories(scenarios: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The closed-loop states and applied controls of every replanning method, as recorded."""
    out = {}
    for name in scenarios:
        for method in METHODS:
            batch = episodes(planned(name, method))
            out[f"{name}/{method}/x"], out[f"{name}/{method}/u"] = batch.x, batch.u
    return out


def assert_synchronous(name: str) -> None:
    reference = np.load(REFERENCE)
    for method in METHODS:
        never = planned(name, method)
        never.rule = dataclasses.replace(never.rule, threshold=0.0)
        plain = episodes(never)
        policy = planned(name, method)
        assert policy.rule.take_over == 0
        policy.recording = True
        batch, again = episodes(policy), episodes(policy)
        records = policy.records
        for part in ("x", "u"):  # deterministic
            assert np.array_equal(getattr(batch, part), getattr(again, part), equal_nan=True)
        assert (batch.replans > 0).sum() >= 2, f"{method}: too few episodes replan to test anything"
        assert int(batch.replans.sum()) == len(records)
        for e in np.flatnonzero(batch.replans > 0):
            t0 = min(r.t0 for r in records if r.episode == e)
            first = next(r for r in records if r.episode == e and r.t0 == t0)
            # planned from the state measured at the trigger, exactly, and in charge of that step
            assert np.array_equal(first.x, batch.x[e, t0]), f"{method}: episode {e} planned from elsewhere"
            differ = np.flatnonzero(np.any(batch.u[e] != plain.u[e], axis=1))
            assert differ[0] == t0, f"{method}: episode {e} replanned at {t0} but changed step {differ[0]}"
        recorded = reference[f"{name}/{method}/x"]
        first_replan = {
            e: min((r.t0 for r in records if r.episode == e), default=len(recorded[e]))
            for e in range(len(recorded))
        }
        if any(
            not np.array_equal(batch.x[e, : t + 1], recorded[e, : t + 1]) for e, t in first_replan.items()
        ):
            continue  # the steps before any replan differ: this machine rounds otherwise (module docstring)
        for part, got in (("x", batch.x), ("u", batch.u)):
            want = reference[f"{name}/{method}/{part}"]
            assert np.array_equal(got, want, equal_nan=True), (
                f"{name} {method}: {part} differs from the synchronous code's by up to "
                f"{np.nanmax(np.abs(got - want)):.3g}"
            )


def test_take_over_zero_replans_synchronously_on_car_paper() -> None:
    assert_synchronous("car-paper")


@pytest.mark.slow
def test_take_over_zero_replans_synchronously_on_trailers_paper() -> None:
    assert_synchronous("trailers-paper")


def test_a_later_take_over_follows_the_old_nominal_until_its_step_and_is_deterministic() -> None:
    k = 2
    never = planned("car-paper", "tpfc-active")
    never.rule = dataclasses.replace(never.rule, threshold=0.0)
    plain = episodes(never)
    policy = planned("car-paper", "tpfc-active")
    policy.recording = True
    first, second = episodes(policy, take_over=k), episodes(policy, take_over=k)
    assert np.array_equal(first.x, second.x) and np.array_equal(first.u, second.u)
    records = policy.records
    assert len(records) >= 3 and int(first.replans.sum()) == len(records)
    assert policy.late.sum() == 0  # the inline executor is never late
    # episode 0's first replan: its controls are the never-replanning ones until it takes over
    t0 = min(r.t0 for r in records if r.episode == 0)
    differ = np.flatnonzero(np.any(first.u[0] != plain.u[0], axis=1))
    assert differ[0] == t0
    # …and it was planned from where the old nominal's feedback would take the state from the trigger
    nominal = policy.nominal
    predicted = ahead(
        policy.problem, first.x[0, t0 - k], t0 - k, steps=k, nominal=(nominal.x, nominal.u, policy.gains.K)
    )
    record = next(r for r in records if r.episode == 0 and r.t0 == t0)
    np.testing.assert_allclose(record.x, predicted, rtol=0, atol=1e-12)
    assert not np.allclose(record.x, first.x[0, t0], atol=1e-6)  # the noise made the two differ


def test_the_scenarios_take_over_reaches_every_replanning_method() -> None:
    sc = scenario("car-paper")
    later = sc.spec.model_copy(update={"replan": ReplanSection(take_over=3)})
    guess = scenario_guess(sc)
    for method in METHODS:
        assert make_policy(Scenario(later, sc.path), method, guess).rule.take_over == 3
        assert make_policy(sc, method, guess).rule.take_over == 0
    with pytest.raises(ValueError, match="take_over"):
        ReplanSection.model_validate({"take_over": -1})


def test_a_worker_that_waits_gives_the_inline_trajectory() -> None:
    policy = planned("car-paper", "tlqr")
    inline = episodes(policy, take_over=1)
    assert isinstance(policy.executor, Inline)
    with beside_the_loop(policy, waits=True) as same:
        assert isinstance(same, Replanning) and isinstance(same.executor, ReplanWorker)
        beside = episodes(same)
    assert isinstance(policy.executor, Inline) and policy.rule.take_over == 1
    assert inline.replans.sum() > 0
    assert np.array_equal(inline.x, beside.x) and np.array_equal(inline.u, beside.u)


def test_in_real_time_the_take_over_is_at_least_one_step() -> None:
    policy = planned("car-paper", "tpfc-active")
    with beside_the_loop(policy, waits=False):
        assert policy.rule.take_over == 1 and isinstance(policy.executor, ReplanWorker)
    assert policy.rule.take_over == 0 and isinstance(policy.executor, Inline)
    with beside_the_loop(policy, waits=True):  # lockstep, synchronous: nothing runs beside the loop
        assert isinstance(policy.executor, Inline)


def test_a_replan_that_finishes_late_takes_over_at_the_next_step_and_is_counted() -> None:
    policy = planned("car-paper", "tpfc-active")
    nom, pb = policy.nominal, policy.problem
    t = 24
    pushed = nom.x[t] + np.array([-0.25, 0.12, 0.15, 0.0])  # where episode 0 at ε = 0.1 replans
    with beside_the_loop(policy, waits=False):
        policy.start(1)
        for s in range(t):
            policy.act(s, nom.x[s][None])
        assert policy.cost_fraction(t, pushed[None])[0] > policy.rule.threshold
        policy.act(t, pushed[None])  # the replan is submitted, to take over at t + 1
        pending = policy.in_flight(0)
        assert pending is not None and pending.step == t + 1
        assert not pending.ticket.done()  # a solve takes milliseconds: step t + 1 comes first
        u_late = policy.act(t + 1, nom.x[t + 1][None])
        np.testing.assert_array_equal(u_late, pb.clip(nom.u[t + 1][None]))  # the old nominal still
        deadline = time.monotonic() + 30.0
        while not pending.ticket.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        done = pending.ticket.result()
        assert done is not None
        x = nom.x[t + 2]
        u = policy.act(t + 2, x[None])[0]
    assert done.plan.t0 == t + 1 and policy.late[0] == 1 and policy.stats().replans[0] == 1
    assert policy.in_flight(0) is None
    # re-aligned: the feedback about the replanned nominal at t + 2, a step after the one it was for
    law = pb.clip(done.plan.u[t + 2] + done.K[t + 2] @ (x - done.plan.x[t + 2]))
    np.testing.assert_allclose(u, law, rtol=0, atol=1e-12)
    assert not np.allclose(u, pb.clip(nom.u[t + 2]), atol=1e-3)


@pytest.mark.slow
def test_a_real_time_companion_replans_beside_the_loop_and_drops_no_control(tmp_path: Path) -> None:
    """`tpfc run car --eps 0.3 --realtime`: the vehicle on the wall clock, the companion's replans on
    its worker (the vehicle says SIM_LOCKSTEP 0)."""
    done = tpfc("run", "car", "--eps", "0.3", "--realtime", "--gcs", "none", "--out", str(tmp_path),
                "--json", str(tmp_path / "run.json"))  # fmt: skip
    assert done.returncode == 0, done.stderr
    run = json.loads((tmp_path / "run.json").read_text())
    (companion,) = [json.loads(p.read_text()) for p in tmp_path.glob("companion-*.json")]
    (vehicle,) = [json.loads(p.read_text()) for p in tmp_path.glob("episode-*.json")]
    assert run["reached_goal"] and companion["replans"] > 0 and companion["replan_failures"] == 0
    assert 0 <= companion["replans_late"] <= companion["replans"]
    assert vehicle["dropped"]["companion"].get("stale_control", 0) == 0
    assert len(vehicle["latencies_s"]) == vehicle["steps"] == 229  # every state got its own control


if __name__ == "__main__":
    np.savez_compressed(REFERENCE, **synchronous_trajectories(("car-paper", "trailers-paper")))
