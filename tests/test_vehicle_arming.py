"""The arming and failsafe machine on a fake clock, then the composed Vehicle on a real PyBullet
world, driven message by message on a fake clock with links that record what they were given."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from vehicle_fakes import COMPANION, GCS, FakeClock, FakeLink, command, sent_by

from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.mavlink.vehicle import SimOptions, Vehicle
from tpfc.app.mavlink.vehicle.arming import Arming, ArmState, Cause, Do, Verdict
from tpfc.app.mavlink.vehicle.failsafe import HOVER_S, STOP_S

DT = 0.1


def machine(
    clock: FakeClock,
    *,
    airborne: bool = False,
    lockstep: bool = True,
    speed: float | None = None,
    timeout: list[float] | None = None,
    retry: list[float] | None = None,
) -> Arming:
    """A machine for two controls, 0.1 s periods, FS_TIMEOUT `timeout[0]` (3 s) and CTL_RETRY
    `retry[0]` (0.1 s) read each time."""
    limit, again = timeout or [3.0], retry or [0.1]
    return Arming(clock, dt=DT, nu=2, airborne=airborne, lockstep=lockstep, speed=speed,
                  timeout=lambda: limit[0], retry=lambda: again[0])  # fmt: skip


def wake(clock: FakeClock, arm: Arming) -> Do:
    """Sleep until the machine's deadline, as the vehicle's select does, and tick."""
    clock.advance(arm.deadline() - clock.t + 1e-6)
    return arm.tick()


# --- the arming and failsafe machine -------------------------------------------------------------


def test_a_silent_companion_gets_the_state_again_each_retry_interval_then_the_failsafe_stops_it() -> None:
    clock = FakeClock()
    arm = machine(clock)
    arm.arm()
    arm.state_sent(0)
    sent_at = clock.t
    assert arm.state is ArmState.ARMED and arm.deadline() == pytest.approx(clock.t + 0.1)
    clock.advance(0.099)
    assert arm.tick() is Do.WAIT
    clock.advance(0.002)
    assert arm.tick() is Do.RESEND_STATE and arm.deadline() == pytest.approx(clock.t + 0.1)
    resends, do = 1, Do.RESEND_STATE
    while do is Do.RESEND_STATE:
        do = wake(clock, arm)
        resends += do is Do.RESEND_STATE
    # every 0.1 s until FS_TIMEOUT, which counts from the first send, not from the last retry
    assert do is Do.FAILSAFE and resends == 29 and clock.t - sent_at == pytest.approx(3.0, abs=1e-5)
    assert arm.state is ArmState.FAILSAFE_STOP and arm.cause is Cause.FAILSAFE
    assert arm.why == "no control for 3 s"
    assert arm.control(0, np.ones(2)).verdict is Verdict.IGNORED  # too late: the vehicle has taken over
    steps = 0
    while arm.failsafe_over(landed=False) is None:
        assert arm.tick() is Do.STOP  # due at once, then once a period
        steps += 1
        assert arm.tick() is Do.WAIT
        clock.advance(DT + 1e-6)
    assert arm.failsafe_over(landed=False) == "stopped" and steps == round(STOP_S / DT)
    arm.disarm()
    assert arm.state is ArmState.DISARMED and arm.tick() is Do.WAIT


def test_an_airborne_vehicle_hovers_for_a_while_then_lands_and_only_landing_ends_it() -> None:
    clock = FakeClock()
    arm = machine(clock, airborne=True, lockstep=False, timeout=[0.5])
    arm.arm()
    arm.state_sent(0)
    clock.advance(0.07)
    assert arm.control(0, np.array([1.0, 2.0])).verdict is Verdict.HELD
    clock.advance(0.04)  # the first period is due
    assert arm.tick() is Do.CONTROL and arm.latest_u.tolist() == [1.0, 2.0]
    clock.advance(DT)
    assert arm.tick() is Do.CONTROL  # 0.14 s old: still fresh (up to 1.5 periods)
    clock.advance(DT)
    assert arm.tick() is Do.HOVER  # stale: hold a level hover, never a stale torque
    clock.advance(0.3)
    assert arm.tick() is Do.FAILSAFE and arm.state is ArmState.FAILSAFE_HOVER
    kinds = []
    for _ in range(round(HOVER_S / DT) + 3):
        kinds.append(arm.tick())
        assert arm.failsafe_over(landed=False) is None
        clock.advance(DT + 1e-6)  # clear of the boundaries, whatever the rounding
    assert kinds == [Do.HOVER] * round(HOVER_S / DT) + [Do.LAND] * 3
    assert arm.state is ArmState.FAILSAFE_LAND and arm.failsafe_over(landed=True) == "landed"


def test_lockstep_steps_only_on_the_control_for_the_pending_state_and_measures_its_latency() -> None:
    clock = FakeClock()
    arm = machine(clock)
    arm.arm()
    arm.state_sent(100_000)
    clock.advance(0.02)
    assert arm.control(0, np.zeros(2)).verdict is Verdict.STALE  # for an older state
    verdict = arm.control(100_000, np.zeros(2))
    assert verdict.verdict is Verdict.STEP and verdict.latency_s == pytest.approx(0.02)
    assert arm.control(100_000, np.zeros(2)).verdict is Verdict.STALE  # answered already
    clock.advance(1.0)
    assert arm.tick() is Do.WAIT  # no state awaits a control: nothing to send again
    assert arm.schedule_state(2)  # unpaced: the next state goes out at once
    arm.state_sent(200_000)
    clock.advance(0.15)
    assert arm.tick() is Do.RESEND_STATE  # its control is late
    clock.advance(0.03)
    verdict = arm.control(200_000, np.zeros(2))  # the answer to the retry, or the first one late
    assert verdict.verdict is Verdict.STEP and verdict.latency_s == pytest.approx(0.18)  # from the first send
    assert arm.control(200_000, np.zeros(2)).verdict is Verdict.STALE  # the other of the two
    assert arm.schedule_state(3)
    arm.state_sent(300_000)
    clock.advance(2.9)
    assert arm.tick() is Do.RESEND_STATE  # the wait for a control counts from the state sent


def test_the_retry_interval_is_read_each_time_and_only_a_lockstep_vehicle_waiting_on_a_state_retries() -> (
    None
):
    clock = FakeClock()
    again = [0.1]
    arm = machine(clock, retry=again)
    arm.arm()
    arm.state_sent(0)
    again[0] = 0.5  # CTL_RETRY may change while armed: the next interval is the new one
    assert wake(clock, arm) is Do.RESEND_STATE and arm.deadline() == pytest.approx(clock.t + 0.5)
    paced = machine(clock, speed=1.0)
    paced.arm()
    paced.state_sent(0)
    assert paced.control(0, np.zeros(2)).verdict is Verdict.STEP
    assert not paced.schedule_state(1)  # held back for its time: not awaited yet
    assert [wake(clock, paced) for _ in range(2)] == [Do.SEND_STATE, Do.SEND_STATE]  # until it is sent
    live = machine(clock, lockstep=False)
    live.arm()
    live.state_sent(0)
    # real time never waits on a state, so it never sends one again: it steps, and stops unanswered
    assert [wake(clock, live) for _ in range(4)] == [Do.CONTROL, Do.STOP, Do.STOP, Do.STOP]


def test_paced_lockstep_sends_each_state_on_its_schedule_and_real_time_takes_the_state_before() -> None:
    clock = FakeClock()
    armed_at = clock.t
    paced = machine(clock, speed=2.0)
    paced.arm()
    paced.state_sent(0)
    assert not paced.schedule_state(4)  # held back until 4 periods at 2× real time
    assert paced.deadline() == pytest.approx(armed_at + 0.2)
    clock.advance(0.19)
    assert paced.tick() is Do.WAIT
    clock.advance(0.02)
    assert paced.tick() is Do.SEND_STATE
    live = machine(clock, lockstep=False)
    live.arm()
    live.state_sent(300_000)
    assert live.control(200_000, np.zeros(2)).verdict is Verdict.HELD  # computed while 300 ms went out
    assert live.control(100_000, np.zeros(2)).verdict is Verdict.STALE


def test_disarming_mid_episode_drops_the_pending_state_and_illegal_transitions_raise() -> None:
    clock = FakeClock()
    limit = [3.0]
    arm = machine(clock, timeout=limit)
    arm.arm()
    arm.state_sent(500_000)
    limit[0] = 0.05  # FS_TIMEOUT may change while armed: the machine reads it each time
    assert arm.deadline() == pytest.approx(clock.t + 0.05)  # now before the retry
    with pytest.raises(RuntimeError, match="arm while armed"):
        arm.arm()
    arm.disarm()
    assert arm.pending_us is None and arm.state_due is None
    assert arm.control(500_000, np.zeros(2)).verdict is Verdict.IGNORED
    clock.advance(10.0)
    assert arm.tick() is Do.WAIT  # no failsafe for a disarmed vehicle
    with pytest.raises(RuntimeError, match="failsafe while disarmed"):
        arm.enter_failsafe("land commanded", Cause.LANDING)
    arm.arm()
    arm.enter_failsafe("land commanded", Cause.LANDING)
    assert arm.cause is Cause.LANDING and arm.in_failsafe
    with pytest.raises(RuntimeError, match="failsafe while failsafe"):
        arm.enter_failsafe("again")


# --- the composed vehicle, message by message ----------------------------------------------------


def control(time_us: int, speed: float, source: tuple[int, int] = COMPANION) -> mavlink.MAVLink_message:
    """SET_ACTUATOR_CONTROL_TARGET: the first control at `speed` of its bound, the others zero."""
    controls = [speed, *[0.0] * 7]
    return sent_by(mavlink.MAVLink_set_actuator_control_target_message(time_us, 0, 1, 1, controls), source)


def companion_ready(vehicle: Vehicle, companion: FakeLink) -> None:
    """The companion's heartbeat and its PLAN_REV for the vehicle's configuration, as routed."""
    vehicle.router.route(companion, sent_by(mavlink.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3), COMPANION))
    rev = vehicle.prearm.cfg_rev
    vehicle.router.route(
        companion, sent_by(mavlink.MAVLink_named_value_int_message(0, b"PLAN_REV", rev), COMPANION)
    )


def test_the_vehicle_refuses_to_arm_without_a_companion_then_flies_lockstep_and_is_disarmed(
    tmp_path: Path,
) -> None:
    clock, gcs, companion = FakeClock(), FakeLink(), FakeLink()
    opts = SimOptions(lockstep=True, out=tmp_path, quiet=True)
    vehicle = Vehicle(load_scenario("car"), gcs, companion, opts, clock)  # type: ignore[arg-type]
    arm = command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    vehicle.router.route(gcs, arm)
    assert gcs.of("COMMAND_ACK")[-1].result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert gcs.texts() == ["arming refused: no companion yet"]
    companion_ready(vehicle, companion)
    vehicle.router.route(gcs, arm)
    assert gcs.of("COMMAND_ACK")[-1].result == mavlink.MAV_RESULT_ACCEPTED and vehicle.arming.armed
    (state,) = companion.of("DEBUG_FLOAT_ARRAY")
    assert state.array_id == 0 and state.time_usec == 0
    for k in range(3):  # the companion answers each state; the vehicle steps on each answer
        clock.advance(0.01)
        stamp = companion.of("DEBUG_FLOAT_ARRAY")[-1].time_usec
        vehicle.router.route(companion, control(stamp + 1, 0.5))  # not the state it waits on
        vehicle.router.route(companion, control(stamp, 0.5))
        assert companion.of("DEBUG_FLOAT_ARRAY")[-1].array_id == k + 1
    vehicle.router.route(gcs, control(300_000, 1.0, GCS))
    vehicle.router.route(gcs, command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0))
    assert not vehicle.arming.armed and "disarmed by command" in gcs.texts()
    record = json.loads((tmp_path / "episode-000.json").read_text())
    assert record["end"] == "disarmed by command" and record["steps"] == 3 and len(record["x"]) == 4
    assert record["u"][0] == pytest.approx([0.35, 0.0])  # 0.5 of the 0.7 bound, no noise
    assert record["latency_median_s"] == pytest.approx(0.01) and record["lockstep"] is True
    assert record["dropped"] == {"gcs": {"control_not_from_companion": 1}, "companion": {"stale_control": 3}}
    assert np.array(record["x"])[-1, 0] > 0  # it moved forward
    vehicle.plant.close()


def test_a_quadrotor_whose_companion_falls_silent_hovers_lands_and_disarms(tmp_path: Path) -> None:
    clock, gcs, companion = FakeClock(), FakeLink(), FakeLink()
    opts = SimOptions(lockstep=True, timeout=0.5, out=tmp_path, quiet=True)
    vehicle = Vehicle(load_scenario("quadrotor"), gcs, companion, opts, clock)  # type: ignore[arg-type]
    companion_ready(vehicle, companion)
    vehicle.router.route(gcs, command(mavlink.MAV_CMD_NAV_TAKEOFF))
    assert vehicle.arming.armed
    clock.advance(0.51)
    vehicle.tick()
    assert vehicle.arming.state is ArmState.FAILSAFE_HOVER
    assert "failsafe: no control for 0.5 s: hover, then land" in gcs.texts()
    assert gcs.of("HEARTBEAT")[-1].system_status == mavlink.MAV_STATE_CRITICAL
    for _ in range(100):
        if not vehicle.arming.armed:
            break
        vehicle.tick()
        clock.advance(DT)
    assert gcs.texts()[-1] == "failsafe: landed, disarmed"
    assert gcs.of("HEARTBEAT")[-1].system_status == mavlink.MAV_STATE_STANDBY
    record = json.loads((tmp_path / "episode-000.json").read_text())
    assert record["end"] == "failsafe" and record["failsafe_step"] == 0
    assert (
        record["steps"] == round(HOVER_S / DT) + 1 and record["x"][-1][2] < 0.15
    )  # hovered, then one landing step
    vehicle.plant.close()


def test_a_lost_state_goes_again_to_the_companion_alone_and_its_answer_steps_the_world_once(
    tmp_path: Path,
) -> None:
    clock, gcs, companion = FakeClock(), FakeLink(), FakeLink()
    opts = SimOptions(lockstep=True, retry=0.2, out=tmp_path, quiet=True)
    vehicle = Vehicle(load_scenario("car"), gcs, companion, opts, clock)  # type: ignore[arg-type]
    assert vehicle.params["CTL_RETRY"] == pytest.approx(0.2)
    companion_ready(vehicle, companion)
    vehicle.router.route(gcs, command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    (first,) = companion.of("DEBUG_FLOAT_ARRAY")
    vehicle.next_heartbeat = clock.t + 60  # no 1 Hz heartbeat round in this test's second
    beats = len(companion.of("HEARTBEAT"))
    clock.advance(0.19)
    vehicle.tick()
    assert len(companion.of("DEBUG_FLOAT_ARRAY")) == 1  # not yet
    clock.advance(0.02)
    vehicle.tick()
    again = companion.of("DEBUG_FLOAT_ARRAY")[-1]
    assert (again.time_usec, again.array_id, again.data) == (first.time_usec, 0, first.data)
    assert len(gcs.of("DEBUG_FLOAT_ARRAY")) == 1  # the ground station needs no second copy
    # before the first step the armed HEARTBEAT goes too: the companion may have lost that one
    assert len(companion.of("HEARTBEAT")) == beats + 1 and companion.of("HEARTBEAT")[-1].base_mode & 128
    vehicle.router.route(companion, control(first.time_usec, 0.5))  # the answer to the retry
    vehicle.router.route(companion, control(first.time_usec, 0.5))  # the first answer, late
    (state1,) = [m for m in companion.of("DEBUG_FLOAT_ARRAY") if m.array_id == 1]
    beats = len(companion.of("HEARTBEAT"))
    clock.advance(0.21)
    vehicle.tick()
    assert companion.of("DEBUG_FLOAT_ARRAY")[-1].time_usec == state1.time_usec
    assert len(companion.of("HEARTBEAT")) == beats  # flying: the state alone
    vehicle.router.route(companion, control(state1.time_usec, 0.5))
    vehicle.router.route(companion, control(first.time_usec, 0.5))  # a control for an older state
    vehicle.router.route(gcs, command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0))
    record = json.loads((tmp_path / "episode-000.json").read_text())
    assert record["steps"] == 2 and record["retries"] == 2
    assert record["dropped"]["companion"] == {"stale_control": 2}
    assert record["latencies_s"] == pytest.approx([0.21, 0.21])  # from the first send of each state
    vehicle.plant.close()
