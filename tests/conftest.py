"""How the tests find their support, and the fixtures every test can use.

pytest puts this directory (tests/) on ``sys.path`` (its default ``prepend`` import mode: tests/ has no
``__init__.py``), and that is the one way a test imports its support: by module name, ``import ros_fixtures``,
``from viz_support import start_viz``, ``from peers import samples``. Support modules are the files here not
named ``test_*`` (a test module never imports another test module); tests/peers/ holds the processes the
tests start, each run as a script.

The fixtures: test isolation for every run (ros_fixtures), the player tests' helpers (players_support),
numba on one thread (numba_support), the session's one reduced demo (demo_support).
"""

import pytest

pytest_plugins = ["ros_fixtures", "players_support", "numba_support", "demo_support"]


def pytest_collection_modifyitems(items):
    """The ``cpu_heavy`` tests form one xdist group: under ``make test``'s two workers they run one after another
    on one worker while the other takes the rest. Two of them at once would ask for more than this machine's two
    cores, and their deadlines (a sim's real time, a restart's seconds) assume they have them."""
    for item in items:
        if item.get_closest_marker("cpu_heavy"):
            item.add_marker(pytest.mark.xdist_group("cpu_heavy"))
