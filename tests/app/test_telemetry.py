"""UDP telemetry: the documented packet layout, and packets arriving on a loopback socket."""

from __future__ import annotations

import socket
import struct

import pytest

from autoski.telemetry import PACKET_SIZE, TelemetryPacket, UdpTelemetry, parse_address


def test_layout_matches_the_documented_offsets() -> None:
    p = TelemetryPacket(sequence=7, t_s=1.25, position_w_m=(10.0, -2.0, -1.5), quaternion_xyzw=(0.0, 0.0, 0.0, 1.0),
                        leg_left_m=-0.01, leg_right_m=0.01, trunk_rad=0.1, speed_mps=4.5, episode_over=True)
    data = p.encode()
    assert len(data) == PACKET_SIZE == 76
    assert data[:4] == b"ASKI"
    assert struct.unpack_from("<H", data, 4)[0] == 1
    assert struct.unpack_from("<H", data, 6)[0] == 1
    assert struct.unpack_from("<I", data, 8)[0] == 7
    assert struct.unpack_from("<d", data, 12)[0] == 1.25
    assert struct.unpack_from("<3d", data, 20) == (10.0, -2.0, -1.5)
    assert struct.unpack_from("<4f", data, 44) == (0.0, 0.0, 0.0, 1.0)
    assert struct.unpack_from("<f", data, 72)[0] == pytest.approx(4.5)
    back = TelemetryPacket.decode(data)
    assert back.sequence == 7 and back.episode_over and back.position_w_m == (10.0, -2.0, -1.5)
    with pytest.raises(ValueError):
        TelemetryPacket.decode(b"XXXX" + data[4:])


def test_packets_arrive_on_loopback() -> None:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2.0)
    tx = UdpTelemetry(("127.0.0.1", rx.getsockname()[1]))
    for k in range(5):
        tx.send(TelemetryPacket(sequence=tx.sequence, t_s=0.1 * k, position_w_m=(k, 0.0, 0.0),
                                quaternion_xyzw=(0.0, 0.0, 0.0, 1.0), leg_left_m=0.0, leg_right_m=0.0, trunk_rad=0.0,
                                speed_mps=2.0))
    got = [TelemetryPacket.decode(rx.recv(1024)) for _ in range(5)]
    tx.close()
    rx.close()
    assert [g.sequence for g in got] == [0, 1, 2, 3, 4]
    assert [g.position_w_m[0] for g in got] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert tx.errors == 0


def test_parse_address() -> None:
    assert parse_address("9870") == ("127.0.0.1", 9870)
    assert parse_address("127.0.0.1:5005") == ("127.0.0.1", 5005)
    for bad in ("host:", "x:70000", "abc"):
        with pytest.raises(ValueError):
            parse_address(bad)
