"""Sessions never overwrite each other: every `tpfc sim` and `tpfc control` numbers its files on
from what is in the folder, and a restarted vehicle leaves the earlier session's files as they were."""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

from test_mavlink import cli, reap

from tpfc.app.runtime.sessions import claim, claim_beside, newest


def test_names_are_claimed_after_every_number_taken_and_never_reused(tmp_path: Path) -> None:
    assert claim(tmp_path, "vehicle", (".tlog", ".rejected.jsonl"), plain_first=True).name == "vehicle.tlog"
    (tmp_path / "vehicle-004.rejected.jsonl").write_text("")  # a session whose log was deleted
    assert (
        claim(tmp_path, "vehicle", (".tlog", ".rejected.jsonl"), plain_first=True).name == "vehicle-005.tlog"
    )
    assert newest(tmp_path, "vehicle", ".tlog") == tmp_path / "vehicle-005.tlog"
    assert [claim(tmp_path, "episode").name for _ in range(2)] == ["episode-000.json", "episode-001.json"]
    (tmp_path / "episode-000.json").unlink()
    assert claim(tmp_path, "episode").name == "episode-002.json"  # on from the highest, not into a gap
    named = tmp_path / "link.tlog"
    assert claim_beside(named) == named and claim_beside(named).name == "link-001.tlog"


def digests(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir() if p.is_file()}


def session(out: Path) -> None:
    """One lockstep car episode: `tpfc control --arm` and `tpfc sim` writing into `out`."""
    companion = cli("control", "--connect", "udpin:127.0.0.1:0", "--scenario", "car", "--arm", "--episodes",
                    "1", "--out", str(out), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)  # fmt: skip
    vehicle = None
    try:
        port = companion.stdout.readline().strip().rsplit(":", 1)[1]
        vehicle = cli("sim", "car", "--lockstep", "--gcs", "none", "--companion", f"udpout:127.0.0.1:{port}",
                      "--episodes", "1", "--out", str(out), stderr=subprocess.DEVNULL)  # fmt: skip
        assert vehicle.wait(timeout=300) == 0 and companion.wait(timeout=60) == 0
    finally:
        reap(companion, vehicle)


def test_a_vehicle_restarted_on_the_same_folder_keeps_every_file_of_the_earlier_session(
    tmp_path: Path,
) -> None:
    session(tmp_path)
    first = digests(tmp_path)
    assert {"vehicle.tlog", "episode-000.json", "companion-000.json"} <= first.keys()
    session(tmp_path)
    second = digests(tmp_path)
    assert {name: second[name] for name in first} == first  # byte for byte
    assert {"vehicle-001.tlog", "episode-001.json", "companion-001.json"} <= second.keys()
    record = json.loads((tmp_path / "episode-001.json").read_text())
    assert (
        record["episode"] == 1 and record["session"] == "vehicle-001.tlog" and record["session_episode"] == 0
    )
    assert record["end"] == "completed" and (tmp_path / "vehicle-001.tlog").stat().st_size > 0
