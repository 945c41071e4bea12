"""MAVSDK (the `mavsdk` 4.x package, a dev dependency) drives `tpfc sim car` + `tpfc control`
through a script shaped like MAVSDK's examples: health, home, version, arm, drive, disarm."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from test_mavlink import cli, reap

pytest.importorskip("mavsdk")
EXAMPLE = Path(__file__).with_name("mavsdk_example.py")


def free_port() -> int:
    """A UDP port free now on 127.0.0.1 (MAVSDK binds it; a race with another process is unlikely)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_mavsdk_example_script_connects_finds_health_home_and_version_arms_and_disarms(
    tmp_path: Path,
) -> None:
    gcs = free_port()
    companion = cli("control", "--connect", "udpin:127.0.0.1:0", "--scenario", "car", "--episodes", "1",
                    "--out", str(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)  # fmt: skip
    vehicle = script = None
    try:
        port = companion.stdout.readline().strip().rsplit(":", 1)[1]
        links = ("--gcs", f"udpout:127.0.0.1:{gcs}", "--companion", f"udpout:127.0.0.1:{port}")
        vehicle = cli(
            "sim", "car", *links, "--episodes", "1", "--out", str(tmp_path), stderr=subprocess.DEVNULL
        )
        script = subprocess.run([sys.executable, str(EXAMPLE), f"udpin://127.0.0.1:{gcs}"],
                                capture_output=True, text=True, timeout=240)  # fmt: skip
        assert script.returncode == 0, script.stdout + script.stderr
        assert vehicle.wait(timeout=30) == 0 and companion.wait(timeout=30) == 0
    finally:
        reap(companion, vehicle)
    said = script.stdout
    expected = ("-- health all ok", "-- home 47.397742 8.545594", "-- version 0.1.0",
                "-- landed ON_GROUND, mode OFFBOARD", "-- armed", "-- disarmed")  # fmt: skip
    for line in expected:
        assert line in said, said
    drove = float(said.split("-- drove ")[1].split()[0])
    record = json.loads((tmp_path / "episode-000.json").read_text())
    assert record["end"] == "disarmed by command" and record["steps"] > 10 and drove > 0.1
