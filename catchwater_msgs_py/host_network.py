"""What this host's network offers DDS: its interfaces, and the kernel's cap on UDP socket buffers.

Across hosts there is no shared memory: clouds go over UDP, and a 320 KB cloud
at 30 Hz loses a fifth of its messages with the kernel's default socket
buffers. The multi-host profile asks for 4 MiB (send and receive); Linux
silently grants at most ``net.core.rmem_max`` / ``net.core.wmem_max``, so
:func:`buffer_warning` says so, with the command that raises the caps.
"""

from __future__ import annotations

import fcntl
import socket
import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

#: Where Linux keeps the caps (per network namespace on some kernels, read-only in a child namespace on others).
SYSCTL_DIR = Path("/proc/sys/net/core")
CAPS = {"receive": "rmem_max", "send": "wmem_max"}
_NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"
_TAGS = {"receive": "receiveBufferSize", "send": "sendBufferSize"}

# linux/sockios.h and linux/if.h
_SIOCGIFFLAGS, _SIOCGIFADDR = 0x8913, 0x8915
_IFF_UP, _IFF_LOOPBACK, _IFF_RUNNING, _IFF_MULTICAST = 0x1, 0x8, 0x40, 0x1000


def profile_buffer_sizes(profile: str | Path) -> dict[str, int]:
    """The largest send and receive buffer sizes a Fast DDS XML profile asks of its UDP transports (bytes);
    a direction the profile leaves to the kernel's default is absent (all of them for a file that does not
    parse: Fast DDS itself then says what is wrong with it)."""
    try:
        root = ET.parse(profile).getroot()
    except (OSError, ET.ParseError):
        return {}
    sizes: dict[str, int] = {}
    for direction, tag in _TAGS.items():
        values = [int(e.text) for e in root.iter(_NS + tag) if e.text and e.text.strip().isdigit()]
        if values:
            sizes[direction] = max(values)
    return sizes


def kernel_buffer_caps(sysctl_dir: Path = SYSCTL_DIR) -> dict[str, int | None]:
    """``{"receive": net.core.rmem_max, "send": net.core.wmem_max}`` in bytes, None where unreadable."""
    caps: dict[str, int | None] = {}
    for direction, name in CAPS.items():
        try:
            caps[direction] = int((sysctl_dir / name).read_text().split()[0])
        except (OSError, ValueError, IndexError):
            caps[direction] = None
    return caps


def _size(n: int) -> str:
    return f"{n / 1048576:g} MiB" if n >= 1048576 and n % 1048576 == 0 else f"{n / 1024:.0f} KiB"


#: What a short buffer costs, by profile (the multi-host one's UDP, the internet gateway's TCP).
MULTIHOST_SHORT = ("UDP", "the multi-host profile", "Large messages from other hosts (particle clouds) will be lost.")
WAN_SHORT = ("TCP", "the internet gateway's profile", "One player's dead line can then stall the game for everyone.")


def buffer_warning(
    asked: dict[str, int], caps: dict[str, int | None] | None = None, what: tuple[str, str, str] = MULTIHOST_SHORT
) -> str | None:
    """The warning for a user when the kernel caps a buffer below what the profile asks, else None.
    ``what``: the sockets, the profile and the consequence, in words (MULTIHOST_SHORT, WAN_SHORT)."""
    caps = kernel_buffer_caps() if caps is None else caps
    short = {d: (asked[d], caps[d]) for d in asked if caps.get(d) is not None and caps[d] < asked[d]}
    if not short:
        return None
    sockets, profile, consequence = what
    short_text = "; ".join(f"{d} {_size(cap)} (the profile asks {_size(want)})" for d, (want, cap) in short.items())
    raise_to = " ".join(f"net.core.{CAPS[d]}={max(asked.values())}" for d in CAPS if d in short)
    return (
        f"catchwater: warning: this host's kernel caps {sockets} socket buffers below what {profile} asks: "
        f"{short_text}. {consequence} To raise the caps, run as root: sysctl -w {raise_to}"
    )


@dataclass(frozen=True)
class Interface:
    """One network interface of this host and its IPv4 address (None without one). ``up``: switched on;
    ``carrier``: it also has a link (a pulled cable or a lost Wi-Fi leaves an interface up without one)."""

    name: str
    address: str | None
    up: bool
    loopback: bool
    multicast: bool
    carrier: bool


def interfaces() -> list[Interface]:
    """This host's network interfaces (this network namespace's), from the kernel."""
    found = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _index, name in socket.if_nameindex():
            request = struct.pack("16s16x", name.encode()[:15])
            try:
                flags = struct.unpack("16xH", fcntl.ioctl(s.fileno(), _SIOCGIFFLAGS, request)[:18])[0]
            except OSError:
                continue
            try:
                address = socket.inet_ntoa(fcntl.ioctl(s.fileno(), _SIOCGIFADDR, request)[20:24])
            except OSError:
                address = None
            up, carrier = bool(flags & _IFF_UP), bool(flags & _IFF_RUNNING)
            found.append(
                Interface(name, address, up, bool(flags & _IFF_LOOPBACK), bool(flags & _IFF_MULTICAST), carrier)
            )
    return found
