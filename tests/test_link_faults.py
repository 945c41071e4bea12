"""The link under faults: `tpfc sim` and `tpfc control` as real processes talking through a relay
(`relay.py`) that loses, duplicates, delays and reorders their datagrams on loopback.

A lockstep episode over a faulty link must end in exactly the state of a clean one (the vehicle
re-sends a state whose control has not come, the companion answers a state it has answered with
the same control, and older states and controls are dropped); a real-time one must still reach its
goal; a companion lost for longer than the failsafe timeout loses that episode but not the next;
parameters and missions get through a lossy link. Every wait is bounded.
"""

from __future__ import annotations

import contextlib
import functools
import json
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from relay import BACK, OUT, Faults, Relay
from test_mavlink import cli, reap

from tpfc.app.domain.scenarios import bundled_dir, load_scenario
from tpfc.app.mavlink.companion.client import VehicleClient
from tpfc.app.mavlink.link import Link, parse_address
from tpfc.app.mavlink.telemetry import STATE_ARRAY

SEED = "4"
# the lockstep session's episodes, in order, and the faults each flies under (each way)
PROFILES = {
    "clean": Faults(),
    "2 % loss": Faults(loss=0.02),
    "5 % loss": Faults(loss=0.05),
    "20 % duplicates": Faults(duplicate=0.2),
    "reordered": Faults(reorder=0.05, hold_s=0.15, delay_s=0.002),
}
# a companion that replans a few times an episode, under the faults that would make it act twice
REPLANNING = {
    "clean": Faults(),
    "20 % duplicates": Faults(duplicate=0.2),
    "reordered": Faults(reorder=0.05, hold_s=0.15),
}
SESSION_S = 120  # the whole session, every episode, on a loaded machine


@dataclass(frozen=True)
class Session:
    """What a pair of processes left behind: the records of each episode and their exit codes."""

    episodes: list[dict]
    companion: list[dict]
    codes: tuple[int | None, int | None]


def parse(data: bytes) -> list[mavlink.MAVLink_message]:
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    return [m for m in parser.parse_buffer(data) or [] if not isinstance(m, mavlink.MAVLink_bad_data)]


def from_vehicle(data: bytes, kind: str) -> list[mavlink.MAVLink_message]:
    return [m for m in parse(data) if m.get_type() == kind and m.get_srcComponent() == 1]


def fly(
    out: Path,
    episodes: int,
    faults: Faults,
    sim_args: tuple[str, ...] = (),
    watch: Callable[[Relay], Callable[[str, bytes], None]] | None = None,
    scenario: str = "car",
) -> Session:
    """A companion (`--arm --episodes K`) and a vehicle (`--episodes K`, seed 4) through a relay."""
    companion = cli("control", "--connect", "udpin:127.0.0.1:0", "--scenario", scenario, "--arm",
                    "--episodes", str(episodes), "--out", str(out),
                    stdout=subprocess.PIPE, **logged(out, "companion"))  # fmt: skip
    vehicle = None
    try:
        port = int(companion.stdout.readline().strip().rsplit(":", 1)[1])
        relay = Relay(port, faults, seed=int(SEED))
        if watch is not None:
            relay.watch = watch(relay)
        with relay:
            vehicle = cli("sim", scenario, "--gcs", "none", "--companion", f"udpout:127.0.0.1:{relay.port}",
                          "--seed", SEED, "--episodes", str(episodes), "--out", str(out), *sim_args,
                          **logged(out, "vehicle"))  # fmt: skip
            codes = (vehicle.wait(timeout=SESSION_S), companion.wait(timeout=30))
    finally:
        reap(companion, vehicle)
    assert all(list(out.glob(f"{stem}-{episodes - 1:03d}.json")) for stem in ("episode", "companion")), (
        last_words(out)
    )
    records = [json.loads((out / f"episode-{k:03d}.json").read_text()) for k in range(episodes)]
    flown = [json.loads((out / f"companion-{k:03d}.json").read_text()) for k in range(episodes)]
    return Session(records, flown, codes)


def logged(out: Path, name: str) -> dict[str, object]:
    """Keyword arguments sending a process's stderr to OUT/NAME.log (read back when a test fails)."""
    return {"stderr": (out / f"{name}.log").open("w")}


def last_words(out: Path) -> str:
    return "\n".join(f"{log.name}: {log.read_text()[-600:]}" for log in sorted(out.glob("*.log")))


def per_episode(records: list[dict], path: Callable[[dict], int]) -> list[int]:
    """A counter the records hold as a running total (a link's drops), episode by episode."""
    totals = [path(r) for r in records]
    return [b - a for a, b in zip([0, *totals], totals, strict=False)]


class EpisodeFaults:
    """A relay's watch: as the vehicle arms (its HEARTBEAT turns armed), the next profile's faults,
    from that datagram on (the arming itself and what leads to the next one fly under them too)."""

    def __init__(self, relay: Relay, profiles: dict[str, Faults] = PROFILES) -> None:
        self.relay, self.profiles, self.armed, self.episode = relay, list(profiles.values()), False, -1

    def __call__(self, direction: str, data: bytes) -> None:
        for hb in from_vehicle(data, "HEARTBEAT") if direction == OUT else []:
            armed = bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed and not self.armed:
                self.episode = min(self.episode + 1, len(self.profiles) - 1)
                self.relay.set_faults(self.profiles[self.episode])
            self.armed = armed


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory: pytest.TempPathFactory) -> Session:
    """One lockstep session, an episode per profile (the relay changes its faults as the vehicle
    arms): with no noise (the vehicle's default ε = 0), every episode flies the same trajectory."""
    out = tmp_path_factory.mktemp("lockstep")
    return fly(out, len(PROFILES), PROFILES["clean"], ("--lockstep",), EpisodeFaults)


def test_a_clean_lockstep_episode_through_the_relay_completes_without_a_retry(lockstep: Session) -> None:
    clean = lockstep.episodes[0]
    assert lockstep.codes == (0, 0), "see the logs beside the records"
    assert clean["end"] == "completed" and clean["failsafe_step"] is None and clean["steps"] == 229
    assert clean["goal_distance_m"] < load_scenario("car").problem.goal_tolerance


@pytest.mark.parametrize("k", range(1, len(PROFILES)), ids=list(PROFILES)[1:])
def test_a_lockstep_episode_under_faults_ends_in_exactly_the_clean_runs_state(
    lockstep: Session, k: int
) -> None:
    ep, clean = lockstep.episodes[k], lockstep.episodes[0]
    assert ep["end"] == "completed" and ep["failsafe_step"] is None and ep["steps"] == clean["steps"]
    assert np.array_equal(np.array(ep["x"]), np.array(clean["x"]))  # every state, the final one too
    assert np.array_equal(np.array(ep["u"]), np.array(clean["u"]))
    stale = per_episode(lockstep.episodes, lambda r: r["dropped"]["companion"].get("stale_control", 0))[k]
    late = per_episode(lockstep.companion, lambda r: r["dropped"].get("late_state", 0))[k]
    answered_again, name = lockstep.companion[k]["retries"], list(PROFILES)[k]
    if "loss" in name:  # lost states or controls: the vehicle asked again, the companion answered again
        assert ep["retries"] > 0 and answered_again > 0
    if name == "20 % duplicates":  # states answered again, the second controls dropped as stale
        assert answered_again > 0 and stale > 0
    if name == "reordered":  # held back past the retry: controls and states older than the awaited
        assert ep["retries"] > 0 and stale > 0 and late > 0
    assert lockstep.companion[k]["steps"] == clean["steps"]  # the policy acted once per state


def twitchy_car(folder: Path) -> Path:
    """The bundled car with a hair-trigger replan threshold (and its mesh paths absolute, so the
    file works from `folder`): its companion replans a few times an episode."""
    text = (bundled_dir() / "car.toml").read_text()
    assert text.count("threshold = 0.1\n") == 1 and 'mesh = "../meshes/' in text
    meshes = (bundled_dir().parent / "meshes").resolve()
    text = text.replace("threshold = 0.1\n", "threshold = 0.002\n").replace(
        'mesh = "../meshes/', f'mesh = "{meshes}/'
    )
    (folder / "car-twitchy.toml").write_text(text)
    return folder / "car-twitchy.toml"


def test_a_replanning_companion_replans_alike_whatever_the_link_duplicates_or_loses(tmp_path: Path) -> None:
    scenario = str(twitchy_car(tmp_path))
    watch = functools.partial(EpisodeFaults, profiles=REPLANNING)
    session = fly(tmp_path, len(REPLANNING), Faults(), ("--lockstep",), watch, scenario)
    assert session.codes == (0, 0), last_words(tmp_path)
    clean, _, reordered = session.episodes
    replans = [c["replans"] for c in session.companion]
    assert replans[0] >= 2 and replans == [replans[0]] * len(REPLANNING)  # a state seen again: no replan
    assert all(c["steps"] == clean["steps"] == 229 for c in session.companion)
    for ep in session.episodes[1:]:
        assert ep["end"] == "completed" and np.array_equal(np.array(ep["x"]), np.array(clean["x"]))
    late = per_episode(session.companion, lambda r: r["dropped"].get("late_state", 0))
    assert session.companion[1]["retries"] > 0 and reordered["retries"] > 0 and late[2] > 0


def test_a_real_time_episode_at_10_percent_loss_and_20_ms_delay_reaches_its_goal(tmp_path: Path) -> None:
    session = fly(tmp_path, 1, Faults(loss=0.1, delay_s=0.02))
    (ep,) = session.episodes
    assert session.codes == (0, 0), last_words(tmp_path)
    assert ep["end"] == "completed" and not ep["lockstep"]
    assert (
        ep["goal_distance_m"] < load_scenario("car").problem.goal_tolerance and ep["collision_step"] is None
    )
    assert ep["retries"] == 0  # real time never waits on a state, so it never asks again


def test_a_companion_lost_past_the_failsafe_timeout_loses_that_episode_and_flies_the_next(
    tmp_path: Path, lockstep: Session
) -> None:
    def dark_at_first_state(relay: Relay) -> Callable[[str, bytes], None]:
        def watch(direction: str, data: bytes) -> None:
            states = [m for m in from_vehicle(data, "DEBUG_FLOAT_ARRAY") if m.name == STATE_ARRAY]
            if direction == OUT and states and relay.counts[OUT].blacked_out == 0:
                relay.blackout(2.0)  # from the episode's first state on, both ways, 4 × FS_TIMEOUT

        return watch

    session = fly(tmp_path, 2, Faults(), ("--lockstep", "--failsafe-timeout", "0.5"), dark_at_first_state)
    lost, next_one = session.episodes
    assert session.codes == (0, 0), last_words(tmp_path)  # nothing hung; one of two failed is no failed run
    assert lost["end"] == "failsafe" and lost["failsafe_step"] == 0 and lost["failed"]
    assert lost["retries"] >= 3  # asked again each 0.1 s until the failsafe at 0.5 s
    assert session.companion[0]["steps"] == 0 and session.companion[0]["end"] == "disarmed"
    assert next_one["end"] == "completed" and next_one["retries"] == 0
    assert np.array_equal(np.array(next_one["x"]), np.array(lockstep.episodes[0]["x"]))


def test_parameters_and_a_mission_get_through_20_percent_loss_both_ways_on_both_links(tmp_path: Path) -> None:
    lossy = Faults(loss=0.2)
    companion = cli("control", "--connect", "udpin:127.0.0.1:0", "--scenario", "car", "--episodes", "1",
                    "--out", str(tmp_path), stdout=subprocess.PIPE,
                    **logged(tmp_path, "companion"))  # fmt: skip
    gcs_link = Link(parse_address("udpin:127.0.0.1:0"), 255, 190)
    gcs = VehicleClient(gcs_link, quiet=True)  # the companion's client, here as a ground station's
    vehicle = None
    try:
        port = int(companion.stdout.readline().strip().rsplit(":", 1)[1])
        with Relay(port, lossy, seed=1) as to_companion, Relay(gcs_link.bound.port, lossy, seed=2) as to_gcs:
            links = ("--companion", f"udpout:127.0.0.1:{to_companion.port}",
                     "--gcs", f"udpout:127.0.0.1:{to_gcs.port}")  # fmt: skip
            vehicle = cli("sim", "car", "--lockstep", *links, "--episodes", "1", "--out", str(tmp_path),
                          **logged(tmp_path, "vehicle"))  # fmt: skip
            gcs.await_heartbeat(60)
            params = gcs.read_params()  # the list, then the missing indices read, until none is
            assert {"FS_TIMEOUT", "CTL_PERIOD", "CTL_U1_MAX"} <= params.keys()
            assert params["CTL_RETRY"] == pytest.approx(0.1)
            upload_goal(gcs, north=5.0, east=4.7)
            arm_and_fly_a_little(gcs, vehicle)
            codes = vehicle.wait(timeout=60), companion.wait(timeout=30)
            assert codes == (0, 0), last_words(tmp_path)
            lost = [relay.counts[d].lost for relay in (to_companion, to_gcs) for d in (OUT, BACK)]
            assert min(lost) > 0  # the relays did lose datagrams, both ways
    finally:
        reap(companion, vehicle)
        gcs_link.close()
    flown = json.loads((tmp_path / "episode-000.json").read_text())
    planned = json.loads((tmp_path / "companion-000.json").read_text())
    assert flown["end"] == "disarmed by command" and flown["steps"] >= 5
    # the companion read the new goal (and the parameters) over its lossy link: it planned for it
    assert planned["goal"] == flown["goal"] and flown["goal"][:2] == pytest.approx([4.7, 5.0], abs=0.012)


def upload_goal(gcs: VehicleClient, *, north: float, east: float) -> None:
    """A one-waypoint mission, as a ground station uploads it over a lossy link: MISSION_COUNT
    again until the item is asked for, then the item again until the MISSION_ACK comes."""
    link = gcs.link
    local, waypoint = mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT
    gcs.await_message(
        lambda m: m.get_type() == "MISSION_REQUEST_INT" and m.seq == 0,
        lambda: link.mav.mission_count_send(1, 1, 1, mavlink.MAV_MISSION_TYPE_MISSION),
        "MISSION_COUNT",
    )
    ack = gcs.await_message(
        lambda m: m.get_type() == "MISSION_ACK",
        lambda: link.mav.mission_item_int_send(
            1, 1, 0, local, waypoint, 0, 1, 0, 0, 0, float("nan"), round(north * 1e4), round(east * 1e4), 0.0
        ),
        "MISSION_ITEM_INT",
    )
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED


def arm_and_fly_a_little(gcs: VehicleClient, vehicle: subprocess.Popen[str]) -> None:
    """Arm (refused until the companion has planned for the new goal), watch five steps, disarm
    (again until the vehicle, done with its one episode, has exited: its ACK may be lost)."""
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    for _ in range(60):
        ack = gcs.await_message(
            lambda m: m.get_type() == "COMMAND_ACK" and m.command == arm,
            lambda: gcs.link.mav.command_long_send(1, 1, arm, 0, 1, 0, 0, 0, 0, 0, 0),
            "arming",
        )
        if ack.result == mavlink.MAV_RESULT_ACCEPTED:
            break
        gcs.pump(1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gcs.await_message(
        lambda m: m.get_type() == "DEBUG_FLOAT_ARRAY" and m.array_id >= 5, lambda: None, "five steps", 60
    )
    for _ in range(40):
        gcs.link.mav.command_long_send(1, 1, arm, 0, 0, 0, 0, 0, 0, 0, 0)
        with contextlib.suppress(subprocess.TimeoutExpired):
            vehicle.wait(timeout=0.5)
            return
    raise AssertionError("the vehicle never took the disarm command")
