"""`tpfc run` over MAVLink: vehicle and companion as two processes on loopback, one episode.

The companion listens on an ephemeral port and prints it; the vehicle then sends to it. Both
write their records into the output directory (the vehicle also the `.tlog` of every message it
sent and received on both links), and this process reads them once both have exited.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

LISTENING = "listening on "


class LinkedRunError(RuntimeError):
    """A process of the linked run failed; the message carries its last words."""


@dataclass(frozen=True)
class LinkedRun:
    vehicle: dict[str, object]
    companion: dict[str, object]
    wall_time_s: float


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "app.cli", *args]


def _tail(proc: subprocess.Popen[str], log: Path) -> str:
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {proc.returncode}"


def run_linked(
    scenario: str,
    method: str,
    eps: float,
    seed: int,
    out: Path,
    gcs: str,
    lockstep: bool = True,
    key: Path | None = None,
    timeout_s: float = 900.0,
) -> LinkedRun:
    """Run one episode as vehicle + companion processes; raise LinkedRunError if either fails."""
    out.mkdir(parents=True, exist_ok=True)
    for old in (*out.glob("episode-*.json"), *out.glob("companion-*.json")):
        old.unlink()
    signing = ["--signing-key", str(key)] if key is not None else []
    start = time.monotonic()
    logs = {"companion": out / "companion.log", "vehicle": out / "vehicle.log"}
    companion = subprocess.Popen(
        _cli("control", "--connect", "udpin:127.0.0.1:0", "--scenario", scenario, "--method", method,
             "--arm", "--episodes", "1", "--out", str(out), *signing),
        stdout=subprocess.PIPE, stderr=logs["companion"].open("w"), text=True,
    )  # fmt: skip
    procs = [companion]
    try:
        line = companion.stdout.readline() if companion.stdout else ""
        if not line.startswith(LISTENING):
            companion.wait(timeout=30)
            raise LinkedRunError(f"companion did not start: {_tail(companion, logs['companion'])}")
        port = line[len(LISTENING) :].strip().rsplit(":", 1)[1]
        vehicle = subprocess.Popen(
            _cli("sim", scenario, "--companion", f"udpout:127.0.0.1:{port}", "--gcs", gcs,
                 "--eps", str(eps), "--seed", str(seed), "--episodes", "1", "--out", str(out),
                 *(["--lockstep"] if lockstep else []), *signing),
            stdout=subprocess.DEVNULL, stderr=logs["vehicle"].open("w"), text=True,
        )  # fmt: skip
        procs.append(vehicle)
        deadline = start + timeout_s
        for name, proc in (("vehicle", vehicle), ("companion", companion)):
            try:
                proc.wait(timeout=max(1.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                raise LinkedRunError(f"the {name} did not finish within {timeout_s:g} s") from None
            if proc.returncode != 0:
                raise LinkedRunError(f"the {name} failed: {_tail(proc, logs[name])}")
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    vehicle_record = json.loads((out / "episode-000.json").read_text())
    companion_record = json.loads((out / "companion-000.json").read_text())
    return LinkedRun(vehicle_record, companion_record, time.monotonic() - start)
