"""``python -m viz``: run the bridge node, or ``python -m viz view FILE`` to open a recording."""

import sys

from viz.cli import view_main
from viz.node import main

if __name__ == "__main__":
    sys.exit(view_main(sys.argv[2:]) if len(sys.argv) > 1 and sys.argv[1] == "view" else main())
