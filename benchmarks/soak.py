"""Soak: K lockstep episodes of one vehicle and one companion, with memory and disk sampled.

Run: python benchmarks/soak.py [--scenario car] [--episodes 50] [--idle 60] [--json F]
Starts `tpfc control --arm --episodes K` and `tpfc sim --lockstep --episodes K` on loopback
(no ground station) in a fresh folder and samples every second the resident memory (VmRSS) of
both processes and the size of the vehicle's files (tlog, episode records). With `--idle S` it
first measures what serving costs on disk while idle: S seconds of a vehicle alone, then with a
companion, then with a companion and a ground station that sends a heartbeat each second.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pymavlink import mavutil

from tpfc.app.runtime.jsonio import write_json


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def size(folder: Path, pattern: str) -> int:
    return sum(p.stat().st_size for p in folder.glob(pattern))


def start_pair(
    scenario: str, out: Path, sim: list[str], control: list[str]
) -> tuple[subprocess.Popen[str], subprocess.Popen[str]]:
    """The companion on an ephemeral port, then the vehicle sending to it."""
    cli = [sys.executable, "-m", "tpfc.app.cli"]
    link = ["--connect", "udpin:127.0.0.1:0"]
    companion = subprocess.Popen(
        [*cli, "control", *link, "--scenario", scenario, "--out", str(out), *control],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    assert companion.stdout is not None
    port = companion.stdout.readline().strip().rsplit(":", 1)[1]
    vehicle = subprocess.Popen(
        [*cli, "sim", scenario, "--companion", f"udpout:127.0.0.1:{port}", "--out", str(out), *sim],
        stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    return vehicle, companion


def stop(*procs: subprocess.Popen[str]) -> None:
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()
        proc.wait(timeout=30)


def idle(scenario: str, seconds: float, out: Path) -> dict[str, float]:
    """Bytes per second the vehicle's tlog grows while it serves idle: alone (nobody on either
    link), with a companion, and with a companion and a ground station."""
    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255, source_component=190)
    port = gcs.port.getsockname()[1]
    alone = subprocess.Popen(
        [sys.executable, "-m", "tpfc.app.cli", "sim", scenario, "--gcs", f"udpout:127.0.0.1:{port}",
         "--companion", "udpout:127.0.0.1:9", "--out", str(out / "alone")],
        stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    time.sleep(5.0)
    begin = size(out / "alone", "vehicle*.tlog")
    time.sleep(seconds)
    rates = {"alone_Bps": (size(out / "alone", "vehicle*.tlog") - begin) / seconds}
    stop(alone)
    vehicle, companion = start_pair(scenario, out, ["--gcs", f"udpout:127.0.0.1:{port}"], [])
    try:
        time.sleep(15.0)  # the companion plans and settles
        for name, heard in (("companion_Bps", False), ("companion_and_gcs_Bps", True)):
            begin, t0 = size(out, "vehicle*.tlog"), time.monotonic()
            while time.monotonic() - t0 < seconds:
                if heard:  # a ground station's heartbeat, once a second as QGC and MAVProxy send it
                    gcs.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, 8, 0, 0, 4)
                second = time.monotonic() + 1.0
                while time.monotonic() < second:
                    gcs.recv_match(blocking=True, timeout=0.1)
            rates[name] = (size(out, "vehicle*.tlog") - begin) / (time.monotonic() - t0)
        return rates
    finally:
        stop(vehicle, companion)
        gcs.close()


def soak(scenario: str, episodes: int, out: Path) -> dict[str, object]:
    vehicle, companion = start_pair(
        scenario, out, ["--lockstep", "--gcs", "none", "--episodes", str(episodes)],
        ["--arm", "--episodes", str(episodes)],
    )  # fmt: skip
    samples, t0 = [], time.monotonic()
    try:
        while vehicle.poll() is None:
            samples.append({
                "t_s": round(time.monotonic() - t0, 1),
                "episodes": len(list(out.glob("episode-*.json"))),
                "vehicle_rss_mb": round(rss_mb(vehicle.pid), 1),
                "companion_rss_mb": round(rss_mb(companion.pid), 1) if companion.poll() is None else None,
                "tlog_bytes": size(out, "vehicle*.tlog"),
                "records_bytes": size(out, "episode-*.json") + size(out, "companion-*.json"),
            })  # fmt: skip
            time.sleep(1.0)
    finally:
        stop(vehicle, companion)
    done = [s for s in samples if isinstance(s["episodes"], int) and s["episodes"] > 0]
    first, last = done[0], samples[-1]
    n = len(list(out.glob("episode-*.json")))
    return {
        "scenario": scenario,
        "episodes": n,
        "vehicle_exit": vehicle.returncode,
        "wall_s": last["t_s"],
        "vehicle_rss_mb": {
            "after_first": first["vehicle_rss_mb"],
            "last": last["vehicle_rss_mb"],
            "max": max(s["vehicle_rss_mb"] for s in samples),
        },
        "companion_rss_mb": {
            "after_first": first["companion_rss_mb"],
            "max": max(s["companion_rss_mb"] or 0 for s in samples),
        },
        "tlog_bytes_per_episode": size(out, "vehicle*.tlog") / max(n, 1),
        "record_bytes_per_episode": (size(out, "episode-*.json") + size(out, "companion-*.json")) / max(n, 1),
        "samples": samples,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="car")
    parser.add_argument("--episodes", type=int, default=50, help="lockstep episodes (0: no soak)")
    parser.add_argument("--idle", type=float, default=0.0, help="seconds of each idle measurement (0: none)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    result: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.idle > 0:
            result["idle"] = idle(args.scenario, args.idle, Path(tmp) / "idle")
            print(f"idle: {json.dumps(result['idle'])}", flush=True)
        if args.episodes > 0:
            soaked = soak(args.scenario, args.episodes, Path(tmp) / "soak")
            result["soak"] = soaked
            print(f"soak: {json.dumps({k: v for k, v in soaked.items() if k != 'samples'})}")
    if args.json is not None:
        write_json(args.json, result, indent=1)


if __name__ == "__main__":
    main()
