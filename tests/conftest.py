"""Test isolation for every run (tests/ros_fixtures.py), then the player tests' helpers (tests/players_support.py)."""

pytest_plugins = ["ros_fixtures", "players_support"]
