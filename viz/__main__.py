"""``python -m viz``: run the bridge node, or ``python -m viz view FILE`` to open a recording."""

import sys

from viz.cli import main

sys.exit(main())
