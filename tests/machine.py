"""What the suite needs of the machine besides .venv: one place that says what is missing, and the mark that
skips a test for it.

``make test`` installs the system packages where it may (scripts/ensure-system-packages.sh: root and apt);
README's "Requirements" names them. A skip for a missing one says ``machine lacks NAME``; the summary lists
them, and ``.ci/run`` fails on any, so a CI machine that lacks one cannot pass as green.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

#: The words every skip for a missing machine requirement starts with (``.ci/run`` looks for them).
SKIP_PREFIX = "machine lacks "
CHROMIUM = Path("/usr/bin/chromium")


def _chromium() -> str | None:
    return None if CHROMIUM.exists() else f"Debian's chromium at {CHROMIUM}"


def _tmux() -> str | None:
    return None if shutil.which("tmux") else "tmux (the keyboard client is driven through it)"


def _netns() -> str | None:
    if os.geteuid() != 0:
        return "root (network namespaces for the multi-host tests)"
    if shutil.which("ip") is None or shutil.which("bridge") is None:
        return "iproute2's ip and bridge (network namespaces for the multi-host tests)"
    return None


def _nat() -> str | None:
    """Routers with NAT for the internet tests: nftables, and TUN devices for their emulated home links."""
    lack = _netns()
    if lack is not None:
        return lack
    if shutil.which("nft") is None:
        return "nftables' nft (NAT routers for the internet-play tests)"
    if not Path("/dev/net/tun").exists():
        return "/dev/net/tun (the emulated home links of the internet-play tests)"
    return None


REQUIREMENTS = {"chromium": _chromium, "tmux": _tmux, "netns": _netns, "nat": _nat}


def missing(name: str) -> str | None:
    """What the machine lacks for ``name`` (a key of REQUIREMENTS), or None when it has it."""
    return REQUIREMENTS[name]()


def needs(name: str) -> pytest.MarkDecorator:
    """Skip the test, saying what is missing, where the machine lacks ``name``."""
    lack = missing(name)
    return pytest.mark.skipif(lack is not None, reason=f"{SKIP_PREFIX}{lack}")
