"""Test isolation for every run: see tests/ros_fixtures.py for the helpers."""

pytest_plugins = ["ros_fixtures"]
