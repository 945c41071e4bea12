"""The MAVLink link on real UDP sockets (127.0.0.1): addresses, keys, per-datagram parsing, signing."""

from __future__ import annotations

import hashlib
import json
import random
import select
import socket
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.mavlink.frames import Origin, model_pose, yaw_enu_to_ned
from tpfc.app.mavlink.link import Address, Link, Tlog, parse_address, read_key, signing_now, statustexts
from tpfc.app.mavlink.telemetry import goal_item, item_to_enu
from tpfc.app.mavlink.vehicle.params import ParamError, Params

KEY = hashlib.sha256(b"correct horse").digest()


def receive(link: Link, want: int = 1, timeout: float = 2.0) -> list[mavlink.MAVLink_message]:
    """Messages on `link` until `want` have arrived or `timeout` passed (bounded)."""
    out: list[mavlink.MAVLink_message] = []
    for _ in range(int(timeout / 0.05)):
        if len(out) >= want:
            break
        select.select([link], [], [], 0.05)
        out.extend(link.receive())
    return out


def pair(key_a: bytes | None = None, key_b: bytes | None = None) -> tuple[Link, Link]:
    """A listening link and a link sending to it, both on ephemeral loopback ports."""
    server = Link(Address("udpin", "127.0.0.1", 0), 1, 1, key_a)
    client = Link(Address("udpout", "127.0.0.1", server.bound.port), 255, 190, key_b)
    return server, client


def heartbeat(link: Link) -> None:
    link.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def test_addresses_parse_and_bad_ones_say_what_is_wrong() -> None:
    assert parse_address("udpout:127.0.0.1:14550") == Address("udpout", "127.0.0.1", 14550)
    assert parse_address("udp:127.0.0.1:14540").mode == "udpin"
    for bad, words in [("tcp:1.2.3.4:5", "expected"), ("udpin:h:x", "not a number"), ("udpout:h:0", "range")]:
        with pytest.raises(ValueError, match=words):
            parse_address(bad)


def test_signing_keys_are_raw_32_bytes_or_a_passphrases_sha256(tmp_path: Path) -> None:
    raw = bytes(range(32))
    (tmp_path / "raw").write_bytes(raw)
    (tmp_path / "phrase").write_text("  correct horse\n")
    (tmp_path / "empty").write_text(" \n")
    assert read_key(tmp_path / "raw") == raw
    assert read_key(tmp_path / "phrase") == KEY
    with pytest.raises(ValueError, match="empty"):
        read_key(tmp_path / "empty")
    with pytest.raises(ValueError, match="missing"):
        read_key(tmp_path / "missing")


def send_raw(link: Link, data: bytes) -> None:
    """Bytes from `link`'s own socket, so the receiver sees its established peer."""
    link.sock.sendto(data, link.peer)


def packed(
    msg: mavlink.MAVLink_message, system: int = 255, key: bytes | None = None, stamp: int = 0
) -> bytes:
    mav = mavlink.MAVLink(None, system, 190)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.timestamp = stamp or signing_now()
    return bytes(msg.pack(mav))


def beat() -> mavlink.MAVLink_message:
    return mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)


def test_garbage_in_one_datagram_never_swallows_the_message_in_the_next() -> None:
    server, client = pair()
    heartbeat(client)
    assert receive(server)[0].get_type() == "HEARTBEAT"
    good = packed(beat())
    send_raw(client, good[:9])  # a header that promises more bytes
    send_raw(client, good)
    send_raw(client, bytes([0xFD]) + random.Random(1).randbytes(200))
    send_raw(client, good)
    send_raw(client, b"hello" + good[:-1] + bytes([good[-1] ^ 0xFF]))
    send_raw(client, good)
    got = receive(server, want=3)
    assert [m.get_type() for m in got] == ["HEARTBEAT"] * 3
    assert server.dropped["truncated"] == 2 and server.dropped["malformed"] >= 2  # prefix, CRC


def test_signing_accepts_the_key_and_drops_unsigned_forged_and_replayed_messages() -> None:
    server, client = pair(KEY, KEY)
    heartbeat(client)
    (first,) = receive(server)
    send_raw(client, packed(beat()))
    send_raw(client, packed(beat(), key=hashlib.sha256(b"x").digest()))
    send_raw(client, bytes(first.get_msgbuf()))  # the same signed bytes again
    send_raw(client, packed(beat(), system=7, key=KEY, stamp=signing_now() - 7_000_000))  # a minute old
    assert receive(server, timeout=0.3) == []
    assert dict(server.dropped) == {"unsigned": 1, "bad_signature": 1, "replayed": 2}
    heartbeat(client)  # a fresh signature with a newer timestamp is fine
    assert len(receive(server)) == 1
    # a Link that has been sending for long keeps its signing clock on the wall clock, so a
    # receiver that joins minutes later accepts it (pymavlink alone adds 10 µs per packet)
    late, veteran = pair(KEY, KEY)
    veteran.mav.signing.timestamp = signing_now() - 30_000_000
    heartbeat(veteran)
    assert len(receive(late)) == 1


def test_a_link_hears_only_its_peer() -> None:
    server, client = pair(KEY, KEY)
    heartbeat(client)
    assert len(receive(server)) == 1
    intruder = Link(Address("udpout", "127.0.0.1", server.bound.port), 255, 190, KEY)
    heartbeat(intruder)  # validly signed, but not the peer this listening link has
    assert receive(server, timeout=0.3) == [] and server.dropped["foreign_sender"] == 1
    heartbeat(server)  # goes to the peer, not the intruder
    assert len(receive(client)) == 1 and receive(intruder, timeout=0.2) == []
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.sendto(packed(beat(), key=KEY), ("127.0.0.1", client.bound.port))  # udpout hears its target only
    assert receive(client, timeout=0.3) == [] and client.dropped["foreign_sender"] == 1
    stranger.close()


def test_only_a_sender_of_acceptable_messages_becomes_an_udpin_links_peer() -> None:
    server = Link(Address("udpin", "127.0.0.1", 0), 1, 1, KEY)
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    attacker.bind(("127.0.0.1", 0))
    attacker.sendto(b"\x00garbage", ("127.0.0.1", server.bound.port))
    attacker.sendto(packed(beat()), ("127.0.0.1", server.bound.port))  # unsigned
    assert receive(server, timeout=0.3) == [] and server.peer is None
    client = Link(Address("udpout", "127.0.0.1", server.bound.port), 255, 190, KEY)
    heartbeat(client)
    assert len(receive(server)) == 1
    heartbeat(server)  # goes to the peer that spoke validly, not to the attacker
    assert len(receive(client)) == 1
    attacker.close()


def test_the_tlog_holds_every_message_in_and_out_for_pymavlink(tmp_path: Path) -> None:
    tlog = Tlog(tmp_path / "x.tlog")
    server = Link(Address("udpin", "127.0.0.1", 0), 1, 1, tlog=tlog)
    client = Link(Address("udpout", "127.0.0.1", server.bound.port), 255, 190)
    heartbeat(client)
    receive(server)
    server.mav.statustext_send(mavlink.MAV_SEVERITY_INFO, b"hello")
    send_raw(client, b"\xfdgarbage")
    receive(server, timeout=0.3)
    tlog.close()
    (line,) = (tmp_path / "x.rejected.jsonl").read_text().splitlines()  # the bytes the tlog cannot hold
    rejected = json.loads(line)
    assert bytes.fromhex(rejected["hex"]) == b"\xfdgarbage" and rejected["reasons"] == ["truncated"]
    log = mavutil.mavlink_connection(str(tmp_path / "x.tlog"))
    kinds = []
    while (m := log.recv_match()) is not None:
        kinds.append(m.get_type())
    assert kinds == ["HEARTBEAT", "STATUSTEXT"]


def test_frames_convert_enu_flu_to_ned_frd() -> None:
    assert yaw_enu_to_ned(0.0) == pytest.approx(np.pi / 2)  # facing east
    x = np.array([1.0, 2.0, np.pi / 2, 0.1])  # car at east 1, north 2, facing north
    pose = model_pose("car", x, x - [0.0, 0.1, 0.0, 0.0], 0.1)
    assert pose.position == pytest.approx([2.0, 1.0, 0.0])
    assert pose.velocity == pytest.approx([1.0, 0.0, 0.0])  # moving north at 1 m/s
    assert pose.euler[2] == pytest.approx(0.0, abs=1e-12)  # heading north
    q = np.zeros(12)
    q[2], q[3], q[4], q[11] = 1.5, 0.1, 0.2, 0.3  # up 1.5 m, rolled, pitched, yawing left
    pose = model_pose("quadrotor", q, q, 0.1)
    assert pose.position[2] == pytest.approx(-1.5)
    assert pose.euler[0] == pytest.approx(0.1) and pose.euler[1] == pytest.approx(-0.2)
    assert pose.rates[2] == pytest.approx(-0.3)


def test_a_goal_survives_the_mission_round_trip_to_a_centimetre() -> None:
    origin = Origin()
    item = goal_item(np.array([5.0, 4.0, 1.5]), 0.3, origin)
    enu, yaw = item_to_enu(item, origin)
    assert enu == pytest.approx([5.0, 4.0, 1.5], abs=0.01) and yaw == pytest.approx(0.3, abs=1e-6)
    item.command = mavlink.MAV_CMD_NAV_LOITER_UNLIM
    with pytest.raises(ValueError, match="NAV_WAYPOINT"):
        item_to_enu(item, origin)


def test_parameters_refuse_out_of_range_read_only_and_armed_changes_with_the_reason() -> None:
    params = Params(load_scenario("car"), eps=0.0, friction=0.9, seed=0, timeout=2.0)
    params.set("TPFC_EPS", 0.2, armed=False)
    assert params["TPFC_EPS"] == 0.2
    cases = [
        ("TPFC_EPS", 5.0, False, "outside"),
        ("TPFC_EPS", float("nan"), False, "outside"),
        ("CTL_PERIOD", 0.2, False, "read-only"),
        ("SIM_FRICTION", 0.5, True, "disarmed"),
        ("CTL_U0_MAX", 0.9, False, "outside"),  # wider than the scenario's 0.7
        ("NOPE", 1.0, False, "no such"),
    ]
    for name, value, armed, words in cases:
        with pytest.raises(ParamError, match=words):
            params.set(name, value, armed)
    params.set("CTL_U0_MAX", 0.5, armed=False)
    assert params.bounds()[1][0] == 0.5 and params["TPFC_EPS"] == 0.2


def test_long_status_texts_travel_in_chunks_and_short_ones_whole() -> None:
    assert len(statustexts("armed", 6, 1)) == 1 and statustexts("armed", 6, 1)[0].id == 0
    text = "param refused: TPFC_REPLAN_THR: can only change while disarmed — ε, μ and friends"
    chunks = statustexts(text, 4, 7)
    mav = mavlink.MAVLink(None, 1, 1)
    # pymavlink shows char arrays as ASCII; the wire holds the UTF-8 bytes after the severity
    wire = [bytes(c.pack(mav))[11:61].split(b"\0")[0] for c in chunks]
    assert b"".join(wire).decode() == text and all(part.decode() for part in wire)  # whole characters
    assert {c.id for c in chunks} == {7} and [c.chunk_seq for c in chunks] == list(range(len(chunks)))


def test_the_tlog_keeps_what_nobody_hears_and_idle_telemetry_only_when_asked_and_never_truncates(
    tmp_path: Path,
) -> None:
    path = tmp_path / "v.tlog"
    path.write_bytes(b"")
    for everything in (False, True):
        tlog = Tlog(path)
        tlog.everything = everything
        nobody = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        nobody.bind(("127.0.0.1", 0))  # a ground-station port nobody reads or answers from
        link = Link(Address("udpout", "127.0.0.1", nobody.getsockname()[1]), 1, 1, tlog=tlog)
        for _ in range(10):
            link.mav.statustext_send(mavlink.MAV_SEVERITY_INFO, b"to nobody")
        tlog.close()
        link.close()
        nobody.close()
    server, client = pair()
    server.tlog = tlog = Tlog(path)
    heartbeat(client)
    receive(server)  # heard: what goes to the client is kept, unless marked as idle telemetry
    server.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"kept", 0, 0))
    server.send(mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0), keep=False)
    tlog.close()
    log = mavutil.mavlink_connection(str(path))
    kinds = []
    while (m := log.recv_match()) is not None:
        kinds.append(m.get_type())
    # the first session's none, the second's ten, then the third's heartbeat in and text out
    assert kinds == ["STATUSTEXT"] * 10 + ["HEARTBEAT", "STATUSTEXT"]
