"""Telemetry: the robot's state streamed over UDP at the camera rate, as the paper's link from
Simulink to its Blender visualiser did (paper 2.3: "data about the skier position, its orientation,
and joint angles are in real-time sent to Blender").

Packet (version 1), little-endian, 76 bytes::

    offset size type     field
    0      4    char[4]  magic b"ASKI"
    4      2    uint16   version (1)
    6      2    uint16   flags (bit 0: episode over)
    8      4    uint32   sequence number (0, 1, 2, ...)
    12     8    float64  t_s
    20     24   float64  x_m, y_m, z_m: mid-ski point in the world frame W (x downhill, y left, z up)
    44     16   float32  qx, qy, qz, qw: base orientation in W
    60     4    float32  leg_left_m (knee joint: extension beyond nominal)
    64     4    float32  leg_right_m
    68     4    float32  trunk_rad (lean, positive left)
    72     4    float32  speed_mps

The sender binds nothing; it sends to 127.0.0.1 unless another host is given.
"""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass
from typing import Any

MAGIC = b"ASKI"
VERSION = 1
_FORMAT = struct.Struct("<4sHHIdddd4f4f")
PACKET_SIZE = _FORMAT.size


@dataclass(frozen=True)
class TelemetryPacket:
    sequence: int
    t_s: float
    position_w_m: tuple[float, float, float]
    quaternion_xyzw: tuple[float, float, float, float]
    leg_left_m: float
    leg_right_m: float
    trunk_rad: float
    speed_mps: float
    episode_over: bool = False

    def encode(self) -> bytes:
        return _FORMAT.pack(MAGIC, VERSION, 1 if self.episode_over else 0, self.sequence & 0xFFFFFFFF, self.t_s,
                            *self.position_w_m, *self.quaternion_xyzw, self.leg_left_m, self.leg_right_m,
                            self.trunk_rad, self.speed_mps)

    @staticmethod
    def decode(data: bytes) -> TelemetryPacket:
        if len(data) != PACKET_SIZE:
            raise ValueError(f"telemetry packet of {len(data)} bytes, expected {PACKET_SIZE}")
        magic, version, flags, seq, t, x, y, z, qx, qy, qz, qw, ll, lr, tr, v = _FORMAT.unpack(data)
        if magic != MAGIC or version != VERSION:
            raise ValueError(f"not an autoski telemetry packet (magic {magic!r}, version {version})")
        return TelemetryPacket(sequence=seq, t_s=t, position_w_m=(x, y, z), quaternion_xyzw=(qx, qy, qz, qw),
                               leg_left_m=ll, leg_right_m=lr, trunk_rad=tr, speed_mps=v, episode_over=bool(flags & 1))


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` or ``PORT`` (host 127.0.0.1); ValueError with the allowed form."""
    host, _, port = text.rpartition(":")
    host = host or "127.0.0.1"
    try:
        number = int(port)
    except ValueError:
        raise ValueError(f"{text!r}: expected HOST:PORT with PORT in [1, 65535]") from None
    if not 1 <= number <= 65535:
        raise ValueError(f"{text!r}: PORT must be in [1, 65535]")
    return host, number


class UdpTelemetry:
    """Sends one packet per call to ``send``; never blocks the loop (errors are counted, not raised)."""

    def __init__(self, address: tuple[str, int]) -> None:
        self.address = address
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sequence = 0
        self.errors = 0

    def send(self, packet: TelemetryPacket) -> None:
        try:
            self.sock.sendto(packet.encode(), self.address)
        except OSError:
            self.errors += 1
        self.sequence += 1

    def close(self) -> None:
        self.sock.close()


class TelemetryHook:
    """Runner hook: one packet per camera period (the truth pose, the IMU orientation, the joints)."""

    def __init__(self, address: tuple[str, int], every: int = 10) -> None:
        self.sender = UdpTelemetry(address)
        self.every = every
        self._tick = 0

    def __call__(self, result: Any, info: Any) -> None:
        due = self._tick % self.every == 0
        self._tick += 1
        if not due:
            return
        tr, ob = result.truth, result.observation
        self.sender.send(TelemetryPacket(
            sequence=self.sender.sequence, t_s=tr.t_s, position_w_m=(tr.x_m, tr.y_m, tr.z_m),
            quaternion_xyzw=tuple(float(v) for v in ob.imu_quaternion_xyzw),  # type: ignore[arg-type]
            leg_left_m=ob.leg_left_m, leg_right_m=ob.leg_right_m, trunk_rad=ob.trunk_rad, speed_mps=tr.speed_mps,
            episode_over=result.status.value != "running"))

    def close(self) -> None:
        self.sender.close()
