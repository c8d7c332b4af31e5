"""Child processes that the kernel stops when the process that started them dies (Linux).

``prctl(PR_SET_PDEATHSIG, sig)`` in the forked child before exec has the kernel send ``sig`` when the
*thread* that forked it ends, so a parent killed with SIGKILL (which cleans up nothing) leaves no child
running on after it. The launcher's children and the viz bridge's recording optimiser start this way.
"""

from __future__ import annotations

import ctypes
import signal
from collections.abc import Callable

#: linux/prctl.h: deliver a signal to this process when the thread that forked it dies.
PR_SET_PDEATHSIG = 1

# Looked up once here: the function run between fork and exec must not import or load anything.
try:
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux: nothing to arm (process groups alone stop the children)
    _prctl = None


def on_parent_death(sig: signal.Signals) -> Callable[[], None]:
    """A ``preexec_fn`` for :class:`subprocess.Popen`: the child gets ``sig`` when its parent dies."""
    number = int(sig)

    def arm() -> None:
        if _prctl is not None:
            _prctl(PR_SET_PDEATHSIG, number, 0, 0, 0)

    return arm
