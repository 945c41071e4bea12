"""One validation for every door: the command line, MAVLink parameter sets and the companion's
check of the vehicle's scenario refuse with one line that names the option, parameter or scenario."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from test_mavlink import cli, ground_station, reap, wait_for

from tpfc.app.domain.limits import LIMITS, LimitError, host, port
from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.mavlink.vehicle.params import Params

BAD_OPTIONS = [
    ("--failsafe-timeout", "-1"),
    ("--failsafe-timeout", "0"),
    ("--retry-interval", "0"),
    ("--friction", "0"),
    ("--episodes", "0"),
    ("--seed", "-1"),
    ("--speed", "0"),
    ("--eps", "1.5"),
]


@pytest.mark.parametrize(("option", "value"), BAD_OPTIONS)
def test_a_value_outside_its_range_is_refused_at_the_command_line_with_one_line(
    tmp_path: Path, option: str, value: str
) -> None:
    out = subprocess.run([sys.executable, "-m", "tpfc.app.cli", "sim", "car", option, value, "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=120)  # fmt: skip
    assert out.returncode == 1 and out.stderr.count("\n") == 1, out.stderr
    assert out.stderr.startswith(f"tpfc: error: {option} {value} outside")
    assert not any(tmp_path.iterdir())  # refused before anything was written


def test_ports_and_hosts_are_named_in_their_errors(tmp_path: Path) -> None:
    for args, words in [
        (
            ("--gcs", "udpout:no-such-host.invalid:14550"),
            "--gcs udpout:no-such-host.invalid:14550: unknown host",
        ),
        (("--companion", "udpout:127.0.0.1:0"), "--companion udpout:127.0.0.1:0: port 0 out of range"),
    ]:
        command = [sys.executable, "-m", "tpfc.app.cli", "sim", "car", *args, "--out", str(tmp_path)]
        out = subprocess.run(command, capture_output=True, text=True, timeout=120)
        assert out.returncode == 1 and words in out.stderr and out.stderr.count("\n") == 1, out.stderr
    with pytest.raises(LimitError, match="port 70000 out of range"):
        port("70000", "--gcs udpout:h:70000", listening=False)
    assert host("localhost", "--gcs") == "127.0.0.1"


def test_the_parameters_are_checked_against_the_same_table_as_the_options() -> None:
    params = Params(load_scenario("car"), eps=0.0, friction=0.9, seed=0, timeout=3.0)
    for key in ("eps", "friction", "seed", "failsafe_timeout", "retry_interval", "replan_threshold"):
        limit = LIMITS[key]
        assert params.table[params.index[str(limit.param)]].limit is limit


def test_a_companion_with_another_scenario_than_the_vehicles_refuses_and_says_so(tmp_path: Path) -> None:
    gcs = ground_station()
    companion = cli("control", "--connect", "udpin:127.0.0.1:0", "--scenario", "trailers",
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    vehicle = None
    try:
        port_number = companion.stdout.readline().strip().rsplit(":", 1)[1]
        gcs_port = gcs.port.getsockname()[1]
        links = ("--gcs", f"udpout:127.0.0.1:{gcs_port}", "--companion", f"udpout:127.0.0.1:{port_number}")
        vehicle = cli("sim", "car", *links, "--out", str(tmp_path), stderr=subprocess.DEVNULL)
        # what the companion says reaches the ground station, also what it said before it was heard
        texts = [wait_for(gcs, "STATUSTEXT", lambda m: m.get_srcComponent() == 191, timeout=120).text]
        texts.append(wait_for(gcs, "STATUSTEXT", lambda m: m.get_srcComponent() == 191, timeout=30).text)
        _, err = companion.communicate(timeout=30)
    finally:
        reap(companion, vehicle)
    assert texts[0].startswith("planned") and texts[1].startswith("refused: the vehicle flies a car")
    assert companion.returncode == 1
    last = err.strip().splitlines()[-1]
    assert last.startswith("tpfc: error: the vehicle flies a car model") and "--scenario trailers" in last
