"""``python -m viz``: run the bridge node, or ``python -m viz view FILE`` to open a recording."""

import sys

if len(sys.argv) > 1 and sys.argv[1] == "view":
    from viz.cli import view_main

    sys.exit(view_main(sys.argv[2:]))

from viz.node import main

sys.exit(main())
