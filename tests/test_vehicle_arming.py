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
) -> Arming:
    """A machine for two controls, 0.1 s periods, FS_TIMEOUT `timeout[0]` (3 s) read each time."""
    limit = timeout or [3.0]
    return Arming(
        clock, dt=DT, nu=2, airborne=airborne, lockstep=lockstep, speed=speed, timeout=lambda: limit[0]
    )


# --- the arming and failsafe machine -------------------------------------------------------------


def test_a_silent_companion_stops_a_ground_vehicle_after_the_timeout_then_it_disarms() -> None:
    clock = FakeClock()
    arm = machine(clock)
    arm.arm()
    arm.state_sent(0)
    assert arm.state is ArmState.ARMED and arm.deadline() == pytest.approx(clock.t + 3.0)
    clock.advance(2.99)
    assert arm.tick() is Do.WAIT
    clock.advance(0.02)
    assert arm.tick() is Do.FAILSAFE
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
    assert arm.schedule_state(2)  # unpaced: the next state goes out at once
    arm.state_sent(200_000)
    clock.advance(2.0)
    assert arm.tick() is Do.WAIT  # the wait for a control counts from the state sent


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
    limit[0] = 0.5  # FS_TIMEOUT may change while armed: the machine reads it each time
    assert arm.deadline() == pytest.approx(clock.t + 0.5)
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
