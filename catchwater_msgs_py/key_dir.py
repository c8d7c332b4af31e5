"""Where a user's keys live on a host: one rule for the signing keys (catchwater_trust/signing.py) and for
the internet link's certificate (catchwater_msgs_py/wan.py), which the ROS environment needs before any
node exists."""

from __future__ import annotations

import os
from pathlib import Path

#: The directory of the keys, when not the default (see :func:`key_dir`).
KEYS_VARIABLE = "CATCHWATER_KEYS"


def key_dir() -> Path:
    """``$CATCHWATER_KEYS``, else ``keys/`` in the player state directory (``$CATCHWATER_STATE_DIR``,
    ``$XDG_STATE_HOME/catchwater`` or ``~/.local/state/catchwater``): every process of one user on one
    host finds the same keys without being told."""
    if os.environ.get(KEYS_VARIABLE):
        return Path(os.environ[KEYS_VARIABLE])
    if os.environ.get("CATCHWATER_STATE_DIR"):
        return Path(os.environ["CATCHWATER_STATE_DIR"]) / "keys"
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "catchwater" / "keys"
