"""Test isolation for every run (tests/ros_fixtures.py), the player tests' helpers (tests/players_support.py), numba on one thread (tests/numba_support.py)."""

pytest_plugins = ["ros_fixtures", "players_support", "numba_support"]
