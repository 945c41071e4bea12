"""One shutdown path: SIGINT and SIGTERM to the vehicle and the companion mid-episode leave both
records (interrupted), a disarm and a STATUSTEXT for the ground station, a readable tlog, and
exit 130 / 143; a vehicle whose every episode failed exits non-zero."""

from __future__ import annotations

import json
import signal
from collections.abc import Callable
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink
from test_mavlink import arm_until_accepted, armed, flight, ground_station, wait_for


def from_the_vehicle(words: str) -> Callable[[mavlink.MAVLink_message], bool]:
    """A STATUSTEXT of the vehicle's own (component 1), not one it forwards from the companion."""
    return lambda m: m.get_srcComponent() == 1 and words in m.text


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_to_both_processes_mid_episode_records_disarms_and_exits_128_plus_it(
    tmp_path: Path, sig: signal.Signals
) -> None:
    gcs = ground_station()
    with flight(tmp_path, "car", gcs, ("--speed", "1"), ("--arm",)) as (vehicle, companion):
        wait_for(gcs, "HEARTBEAT", armed, timeout=120)
        wait_for(gcs, "LOCAL_POSITION_NED", lambda m: m.y > 0.5)  # a second or so into the episode
        companion.send_signal(sig)  # first, so it is interrupted before it could see the disarm
        vehicle.send_signal(sig)
        told = wait_for(gcs, "STATUSTEXT", from_the_vehicle("interrupted"), timeout=10)
        assert told.text == f"{sig.name}: episode interrupted, disarmed"
        assert not armed(wait_for(gcs, "HEARTBEAT", lambda m: m.get_srcComponent() == 1, timeout=5))
        assert vehicle.wait(timeout=10) == 128 + sig and companion.wait(timeout=10) == 128 + sig
    record = json.loads((tmp_path / "episode-000.json").read_text())
    assert record["end"] == "interrupted" and 5 < record["steps"] < 200 and not record["failed"]
    ours = json.loads((tmp_path / "companion-000.json").read_text())
    assert ours["end"] == f"interrupted ({sig.name})" and ours["steps"] >= record["steps"] - 1
    log = mavutil.mavlink_connection(str(tmp_path / "vehicle.tlog"))
    texts = []
    while (m := log.recv_match()) is not None:
        texts += [m.text] if m.get_type() == "STATUSTEXT" else []
    assert "armed" in texts and told.text in texts


def test_a_vehicle_whose_every_episode_failed_exits_non_zero(tmp_path: Path) -> None:
    gcs = ground_station()
    with flight(tmp_path, "car", gcs, ("--failsafe-timeout", "0.5")) as (vehicle, companion):
        wait_for(gcs, "NAMED_VALUE_INT", lambda m: m.name == "PLAN_REV" and m.value > 0, timeout=120)
        wait_for(gcs, "HEARTBEAT", lambda m: m.get_srcComponent() == 191)
        companion.send_signal(signal.SIGSTOP)  # planned, heard, then never answers a state
        try:
            arm_until_accepted(gcs, timeout=10)
            wait_for(gcs, "STATUSTEXT", lambda m: "stopped, disarmed" in m.text, timeout=10)
            assert vehicle.wait(timeout=30) == 1
        finally:
            companion.send_signal(signal.SIGCONT)
    record = json.loads((tmp_path / "episode-000.json").read_text())
    assert record["end"] == "failsafe" and record["failsafe_step"] == 0 and record["failed"]
