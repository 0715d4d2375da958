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

The sender binds nothing. ``parse_address`` accepts loopback only (127.0.0.0/8, ``localhost``, ``[::1]``) unless
remote hosts are allowed (``--udp-allow-remote``), and never 0.0.0.0, ``::``, broadcast or multicast addresses.
Send errors never stop the run: they are counted, and the first one's text is kept for the summary.
"""

from __future__ import annotations

import ipaddress
import math
import re
import socket
import struct
from dataclasses import dataclass
from typing import Any

from autoski.config import error_reason

MAGIC = b"ASKI"
VERSION = 1
FLAG_EPISODE_OVER = 1
_FORMAT = struct.Struct("<4sHHIdddd4f4f")
PACKET_SIZE = _FORMAT.size
_FLOAT32_MAX = 3.4028234663852886e38
_HOST_LABEL = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")
_LOOPBACK_HINT = "telemetry goes to loopback only (127.0.0.1, localhost, [::1])"


def _f32(value: float) -> float:
    """``value`` as a float32 can hold it: beyond the float32 range it is +-inf (packing never overflows)."""
    v = float(value)
    return math.copysign(math.inf, v) if math.isfinite(v) and abs(v) > _FLOAT32_MAX else v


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
        floats = (*self.quaternion_xyzw, self.leg_left_m, self.leg_right_m, self.trunk_rad, self.speed_mps)
        return _FORMAT.pack(MAGIC, VERSION, FLAG_EPISODE_OVER if self.episode_over else 0,
                            self.sequence & 0xFFFFFFFF, float(self.t_s), *(float(v) for v in self.position_w_m),
                            *(_f32(v) for v in floats))

    @staticmethod
    def decode(data: bytes) -> TelemetryPacket:
        if len(data) != PACKET_SIZE:
            raise ValueError(f"telemetry packet of {len(data)} bytes, expected {PACKET_SIZE}")
        magic, version, flags, seq, t, x, y, z, qx, qy, qz, qw, ll, lr, tr, v = _FORMAT.unpack(data)
        if magic != MAGIC or version != VERSION:
            raise ValueError(f"not an autoski telemetry packet (magic {magic!r}, version {version})")
        return TelemetryPacket(sequence=seq, t_s=t, position_w_m=(x, y, z), quaternion_xyzw=(qx, qy, qz, qw),
                               leg_left_m=ll, leg_right_m=lr, trunk_rad=tr, speed_mps=v,
                               episode_over=bool(flags & FLAG_EPISODE_OVER))


def _not_a_target(ip: ipaddress.IPv4Address | ipaddress.IPv6Address) -> str:
    """Why ``ip`` is no address to send telemetry to ("" when it is one)."""
    if ip.is_unspecified:
        return f"{ip} means any address, not one to send to"
    if ip == ipaddress.IPv4Address("255.255.255.255"):
        return f"{ip} is the broadcast address"
    if ip.is_multicast:
        return f"{ip} is a multicast address"
    return ""


def _is_host_name(host: str) -> bool:
    labels = host.removesuffix(".").split(".")
    return (len(host) <= 253 and all(_HOST_LABEL.match(label) for label in labels)
            and not labels[-1].isdigit())  # "127.1", "0": not IP addresses in this form, and no names either


def parse_address(text: str, allow_remote: bool = False) -> tuple[str, int]:
    """``PORT``, ``HOST:PORT`` or ``[IPV6]:PORT`` as (host, port); the host is 127.0.0.1 when omitted and
    ``localhost`` is 127.0.0.1. Without ``allow_remote`` only loopback is accepted (127.0.0.0/8, ``localhost``,
    ``::1``; literal IPs are checked without any DNS lookup); with it, host names and other IPs are accepted too.
    0.0.0.0, ``::``, broadcast and multicast addresses are never accepted. ValueError: one line with the reason
    and the allowed form."""
    form = "expected PORT, HOST:PORT or [IPV6]:PORT with PORT in [1, 65535]"
    bracketed = text.startswith("[")
    if bracketed:
        close = text.find("]")
        if close < 0 or text[close + 1:close + 2] != ":":
            raise ValueError(f"{text!r}: {form}")
        host, port_text = text[1:close], text[close + 2:]
    else:
        host, _, port_text = text.rpartition(":")
        if ":" in host:
            raise ValueError(f"{text!r}: an IPv6 address goes in brackets, e.g. [::1]:{port_text or 'PORT'}")
    if not (port_text.isascii() and port_text.isdigit()):
        raise ValueError(f"{text!r}: {form}")
    port = int(port_text)
    if not 1 <= port <= 65535:
        raise ValueError(f"{text!r}: PORT {port} is outside the allowed range [1, 65535]")
    if not host and not bracketed:
        return "127.0.0.1", port
    if not bracketed and host.lower() in ("localhost", "localhost."):
        return "127.0.0.1", port
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        ip = None
    if bracketed and (ip is None or ip.version != 6):
        raise ValueError(f"{text!r}: brackets hold an IPv6 address, e.g. [::1]:{port}")
    if ip is not None:
        if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
            ip = ip.ipv4_mapped
        why = _not_a_target(ip)
        if why:
            raise ValueError(f"{text!r}: {why}; {_LOOPBACK_HINT}, or with --udp-allow-remote to another host")
        if not (ip.is_loopback or allow_remote):
            raise ValueError(f"{text!r}: {_LOOPBACK_HINT}; pass --udp-allow-remote to send to {ip}")
        return str(ip), port
    if not _is_host_name(host):
        raise ValueError(f"{text!r}: {host!r} is neither a host name nor an IP address ({form})")
    if not allow_remote:
        raise ValueError(f"{text!r}: {_LOOPBACK_HINT}; pass --udp-allow-remote to send to {host}")
    return host, port


def format_address(address: tuple[str, int]) -> str:
    """``host:port`` (``[host]:port`` for IPv6)."""
    host, port = address
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _resolve(address: tuple[str, int]) -> tuple[socket.AddressFamily, tuple[Any, ...]]:
    """The socket family and the destination of ``address``: a literal IP as it is, a name looked up once
    (the first answer), refused (ValueError) when it is no address to send to."""
    host, port = address
    try:
        ip = ipaddress.ip_address(host.split("%", 1)[0])
    except ValueError:
        family, _, _, _, target = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        ip = ipaddress.ip_address(str(target[0]).split("%", 1)[0])
    else:
        family, target = (socket.AF_INET6 if ip.version == 6 else socket.AF_INET), (host, port)
    why = _not_a_target(ip)
    if why:
        raise ValueError(f"{host} resolves to {ip}: {why}" if str(ip) != host else why)
    return family, tuple(target)


class UdpTelemetry:
    """Sends one packet per call to ``send``; never blocks the loop nor raises: errors (a host that cannot
    be resolved, an unreachable network, a full buffer) are counted in ``errors`` and the first one's text is
    kept in ``first_error``."""

    def __init__(self, address: tuple[str, int]) -> None:
        self.address = address
        self.sequence = 0
        self.errors = 0
        self.packets_sent = 0
        self.first_error = ""
        self.sock: socket.socket | None = None
        self._target: tuple[Any, ...] = address
        try:
            family, self._target = _resolve(address)
            self.sock = socket.socket(family, socket.SOCK_DGRAM)
            self.sock.setblocking(False)
        except (OSError, ValueError, UnicodeError, IndexError) as exc:  # IndexError: no answer
            self.sock = None
            self._note(f"cannot send to {format_address(address)}: {error_reason(exc)}")

    def _note(self, text: str) -> None:
        if not self.first_error:
            self.first_error = text

    def send(self, packet: TelemetryPacket) -> None:
        try:
            if self.sock is None:
                raise OSError("no socket")
            self.sock.sendto(packet.encode(), self._target)
        except (OSError, ValueError, OverflowError, struct.error) as exc:
            self.errors += 1
            self._note(error_reason(exc))
        else:
            self.packets_sent += 1
        self.sequence += 1

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()




class TelemetryHook:
    """Episode hook: one packet per camera period (``on_tick``: the truth pose, the IMU orientation, the joints),
    and at the end (``on_end``) the final state with the episode-over flag, whatever the tick count."""

    needs_camera = False

    def __init__(self, address: tuple[str, int], every: int = 10) -> None:
        if every < 1:
            raise ValueError(f"every: {every} is outside the allowed range [1, inf)")
        self.sender = UdpTelemetry(address)
        self.every = every
        self._tick = 0

    def _send(self, result: Any, episode_over: bool) -> None:
        tr, ob = result.truth, result.observation
        self.sender.send(TelemetryPacket(
            sequence=self.sender.sequence, t_s=tr.t_s, position_w_m=(tr.x_m, tr.y_m, tr.z_m),
            quaternion_xyzw=tuple(float(v) for v in ob.imu_quaternion_xyzw),  # type: ignore[arg-type]
            leg_left_m=ob.leg_left_m, leg_right_m=ob.leg_right_m, trunk_rad=ob.trunk_rad, speed_mps=tr.speed_mps,
            episode_over=episode_over))

    def on_tick(self, result: Any, info: Any) -> None:
        due = self._tick % self.every == 0
        self._tick += 1
        if due:
            self._send(result, result.status.value != "running")

    def on_end(self, result: Any) -> None:
        """Send the final state (``result``: the last step result) with flags bit 0 (episode over) set."""
        self._send(result, True)

    def metrics(self) -> dict[str, Any]:
        """``telemetry`` in ``metrics.json``: where the packets went, how many, the send errors."""
        return {"telemetry": self.summary()}

    def summary(self) -> dict[str, object]:
        """``address`` (host:port), ``packets_sent`` (sent without error), ``send_errors`` (packets that could
        not be sent) and ``first_error`` (the first error's text, "" if none)."""
        return {"address": format_address(self.sender.address), "packets_sent": self.sender.packets_sent,
                "send_errors": self.sender.errors, "first_error": self.sender.first_error}

    def close(self) -> None:
        self.sender.close()
