"""UDP telemetry: the documented packet layout, packets arriving on a loopback socket, the final packet with the
episode-over flag, send errors counted (never raised), and the addresses ``parse_address`` accepts and refuses.

Only loopback traffic: remote addresses are only parsed (and refused or accepted), never sent to.
"""

from __future__ import annotations

import errno
import socket
import struct
from types import SimpleNamespace
from typing import Any

import pytest

from autoski.telemetry import PACKET_SIZE, TelemetryHook, TelemetryPacket, UdpTelemetry, parse_address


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


def _result(k: int, status: str = "running") -> Any:
    """A stand-in for ``sim.messages.StepResult`` with the fields the hook reads."""
    truth = SimpleNamespace(t_s=0.01 * k, x_m=float(k), y_m=-0.5 * k, z_m=-0.1 * k, speed_mps=2.0 + k)
    obs = SimpleNamespace(imu_quaternion_xyzw=(0.0, 0.0, 0.0, 1.0), leg_left_m=0.001 * k, leg_right_m=-0.001 * k,
                          trunk_rad=0.01 * k)
    return SimpleNamespace(truth=truth, observation=obs, status=SimpleNamespace(value=status))


def _receiver(family: socket.AddressFamily = socket.AF_INET, host: str = "127.0.0.1") -> socket.socket:
    rx = socket.socket(family, socket.SOCK_DGRAM)
    rx.bind((host, 0))
    rx.settimeout(2.0)
    return rx


def _drain(rx: socket.socket) -> list[TelemetryPacket]:
    got = []
    rx.settimeout(0.2)
    while True:
        try:
            got.append(TelemetryPacket.decode(rx.recv(1024)))
        except TimeoutError:
            return got


def test_hook_sends_every_kth_tick_and_a_final_packet() -> None:
    rx = _receiver()
    port = rx.getsockname()[1]
    hook = TelemetryHook(("127.0.0.1", port), every=3)
    for k in range(7):  # ticks 0, 3, 6 are sent
        hook.on_tick(_result(k), None)
    hook.on_end(_result(7, "finished"))
    got = [TelemetryPacket.decode(rx.recv(1024)) for _ in range(4)]
    hook.close()
    rx.close()
    assert [g.sequence for g in got] == [0, 1, 2, 3]
    assert [g.position_w_m[0] for g in got] == [0.0, 3.0, 6.0, 7.0]
    assert [g.episode_over for g in got] == [False, False, False, True]
    final = got[-1]
    assert final.t_s == pytest.approx(0.07) and final.position_w_m == pytest.approx((7.0, -3.5, -0.7))
    assert final.speed_mps == pytest.approx(9.0) and final.trunk_rad == pytest.approx(0.07)
    assert hook.summary() == {"address": f"127.0.0.1:{port}", "packets_sent": 4, "send_errors": 0, "first_error": ""}


def test_final_packet_is_sent_even_off_the_tick_schedule() -> None:
    rx = _receiver()
    hook = TelemetryHook(("127.0.0.1", rx.getsockname()[1]), every=100)
    for k in range(5):
        hook.on_tick(_result(k), None)  # only tick 0 is due
    hook.on_end(_result(5, "fell"))
    got = _drain(rx)
    hook.close()
    rx.close()
    assert [(g.sequence, g.position_w_m[0], g.episode_over) for g in got] == [(0, 0.0, False), (1, 5.0, True)]
    data = got[-1].encode()
    assert struct.unpack_from("<H", data, 6)[0] & 1 == 1  # flags bit 0 on the wire


def test_ipv6_loopback() -> None:
    if not socket.has_ipv6:
        pytest.skip("no IPv6")
    try:
        rx = _receiver(socket.AF_INET6, "::1")
    except OSError:
        pytest.skip("no IPv6 loopback here")
    port = rx.getsockname()[1]
    address = parse_address(f"[::1]:{port}")
    assert address == ("::1", port)
    hook = TelemetryHook(address, every=1)
    hook.on_end(_result(2, "finished"))
    got = TelemetryPacket.decode(rx.recv(1024))
    hook.close()
    rx.close()
    assert got.episode_over and got.position_w_m[0] == 2.0
    assert hook.summary()["address"] == f"[::1]:{port}" and hook.summary()["send_errors"] == 0


def test_send_to_a_closed_loopback_port_does_not_raise() -> None:
    probe = _receiver()
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    hook = TelemetryHook(("127.0.0.1", port), every=1)
    for k in range(5):
        hook.on_tick(_result(k), None)
    hook.on_end(_result(5, "finished"))
    hook.close()
    summary = hook.summary()
    assert summary["packets_sent"] + summary["send_errors"] == 6  # type: ignore[operator]


class _FailingSocket:
    def __init__(self) -> None:
        self.calls = 0

    def sendto(self, data: bytes, address: Any) -> int:
        self.calls += 1
        if self.calls == 1:
            raise OSError(errno.ENETUNREACH, "Network is unreachable")
        raise BlockingIOError(errno.EAGAIN, "Resource temporarily unavailable")

    def close(self) -> None:
        pass


def test_send_errors_are_counted_and_the_first_is_kept() -> None:
    hook = TelemetryHook(("127.0.0.1", 9), every=1)
    hook.sender.sock.close()  # type: ignore[union-attr]
    hook.sender.sock = _FailingSocket()  # type: ignore[assignment]
    for k in range(3):
        hook.on_tick(_result(k), None)  # never raises
    hook.on_end(_result(3, "finished"))
    hook.close()
    assert hook.summary() == {"address": "127.0.0.1:9", "packets_sent": 0, "send_errors": 4,
                              "first_error": "Network is unreachable"}
    assert hook.sender.sequence == 4


def test_a_name_that_resolves_to_no_target_is_an_error_not_a_crash() -> None:
    # "0" is read as 0.0.0.0 by the resolver (no DNS query): parse_address refuses it; the sender, given it
    # directly, counts errors instead of sending anywhere
    with pytest.raises(ValueError):
        parse_address("0:9000", allow_remote=True)
    hook = TelemetryHook(("0", 9000), every=1)
    hook.on_end(_result(1, "finished"))
    hook.close()
    summary = hook.summary()
    assert summary["packets_sent"] == 0 and summary["send_errors"] == 1
    assert "0.0.0.0" in str(summary["first_error"])


def test_huge_values_are_packed_not_raised() -> None:
    p = TelemetryPacket(sequence=2**40, t_s=1e300, position_w_m=(1e300, 0.0, 0.0), quaternion_xyzw=(0, 0, 0, 1),
                        leg_left_m=1e300, leg_right_m=-1e300, trunk_rad=float("nan"), speed_mps=1e39)
    back = TelemetryPacket.decode(p.encode())
    assert back.leg_left_m == float("inf") and back.leg_right_m == float("-inf") and back.speed_mps == float("inf")
    assert back.position_w_m[0] == 1e300 and back.sequence == 0


@pytest.mark.parametrize(("text", "expected"), [
    ("9870", ("127.0.0.1", 9870)),
    ("127.0.0.1:5005", ("127.0.0.1", 5005)),
    (":5005", ("127.0.0.1", 5005)),
    ("127.1.2.3:1", ("127.1.2.3", 1)),
    ("localhost:65535", ("127.0.0.1", 65535)),
    ("LocalHost:7000", ("127.0.0.1", 7000)),
    ("[::1]:7000", ("::1", 7000)),
    ("[0:0:0:0:0:0:0:1]:7000", ("::1", 7000)),
])
def test_parse_address_accepts_loopback(text: str, expected: tuple[str, int]) -> None:
    assert parse_address(text) == expected
    assert parse_address(text, allow_remote=True) == expected


@pytest.mark.parametrize("text", [
    "192.168.1.20:5005", "10.0.0.1:5005", "8.8.8.8:53", "skier-viewer.local:5005", "example.com:5005",
    "[2001:db8::1]:5005", "[fe80::1]:5005", "localhost.example.com:5005",
])
def test_parse_address_refuses_remote_without_the_flag(text: str) -> None:
    with pytest.raises(ValueError, match="--udp-allow-remote") as exc:
        parse_address(text)
    assert "\n" not in str(exc.value)
    host, port = parse_address(text, allow_remote=True)  # accepted with the flag (parsed only: nothing is sent)
    assert port == int(text.rsplit(":", 1)[1]) and host == text.rsplit(":", 1)[0].strip("[]")


@pytest.mark.parametrize("text", [
    "0.0.0.0:5005", "255.255.255.255:5005", "[::]:5005", "224.0.0.1:5005", "[ff02::1]:5005",
    "[::ffff:0.0.0.0]:5005",
])
def test_parse_address_never_accepts_any_broadcast_or_multicast(text: str) -> None:
    with pytest.raises(ValueError, match="--udp-allow-remote"):  # the hint names the flag ...
        parse_address(text)
    with pytest.raises(ValueError, match=r"any address|broadcast|multicast"):  # ... which does not help here
        parse_address(text, allow_remote=True)


@pytest.mark.parametrize("text", [
    "host:", "x:70000", "abc", "", ":", "0", "127.0.0.1:0", "127.0.0.1:65536", "127.0.0.1:-1", "127.0.0.1: 80",
    "127.0.0.1:+80", "127.0.0.1:8_0", "::1:5005", "[::1]5005", "[::1", "[127.0.0.1]:5005", "[localhost]:5005",
    "127.1:5005", "0:5005", "bad_name:5005", "-lead.example:5005", "a..b:5005",
])
def test_parse_address_refuses_malformed(text: str) -> None:
    for allow_remote in (False, True):
        with pytest.raises(ValueError) as exc:
            parse_address(text, allow_remote=allow_remote)
        assert "\n" not in str(exc.value)
