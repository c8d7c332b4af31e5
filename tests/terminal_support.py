"""A program in a real terminal: a tmux pane on a private tmux server, read as a person reads it."""

from __future__ import annotations

import os
import shlex
import subprocess
import tempfile
from pathlib import Path

from ros_fixtures import wait_until


class Terminal:
    """A ``width`` x ``height`` tmux pane running one command, on a private tmux server."""

    def __init__(self, argv: list[str], env: dict[str, str], log: Path, width: int = 120, height: int = 40):
        self._dir = tempfile.mkdtemp(prefix="cw-tmux-", dir="/tmp")  # socket paths must stay short
        self._tmux = ["tmux", "-f", "/dev/null", "-S", os.path.join(self._dir, "s")]
        # A stale size in the environment, as a shell that exported it (or pytest-xdist's workers) leaves it:
        # the program must draw at the pane's real size all the same.
        env = {**env, "LINES": "24", "COLUMNS": "80"}
        command = f"{shlex.join(argv)} 2>{shlex.quote(str(log))}"
        new = ["new-session", "-d", "-x", str(width), "-y", str(height), "-s", "play", command]
        subprocess.run(
            [*self._tmux, *new, ";", "set-option", "-t", "play", "remain-on-exit", "on"], env=env, check=True
        )

    def keys(self, *keys: str, literal: bool = False) -> None:
        subprocess.run([*self._tmux, "send-keys", "-t", "play", *(["-l"] if literal else []), *keys], check=True)

    def screen(self) -> str:
        out = subprocess.run([*self._tmux, "capture-pane", "-p", "-t", "play"], capture_output=True, text=True)
        return out.stdout

    def styled_screen(self) -> str:
        """The screen with its colours and attributes as escape sequences."""
        out = subprocess.run([*self._tmux, "capture-pane", "-e", "-p", "-t", "play"], capture_output=True, text=True)
        return out.stdout

    def wait_screen(self, *texts: str, timeout: float = 60.0) -> str:
        """The screen once it shows every one of ``texts`` (a program redraws line by line: a capture may
        catch the first lines of a screen before the rest)."""
        try:
            return wait_until(
                lambda: all(t in (s := self.screen()) for t in texts) and s,
                timeout,
                f"{texts!r} on the screen",
                interval=0.1,
            )
        except AssertionError as missing:
            raise AssertionError(f"{missing}; the screen then:\n{self.screen()}") from None

    def rang(self) -> bool:
        """Whether the program in the pane rang the terminal bell (tmux's bell flag)."""
        out = subprocess.run(
            [*self._tmux, "display", "-p", "-t", "play", "#{window_bell_flag}"], capture_output=True, text=True
        )
        return out.stdout.strip() == "1"

    def dead(self) -> bool:
        out = subprocess.run(
            [*self._tmux, "display", "-p", "-t", "play", "#{pane_dead}"], capture_output=True, text=True
        )
        return out.stdout.strip() == "1"

    def close(self) -> None:
        subprocess.run([*self._tmux, "kill-server"], capture_output=True)
