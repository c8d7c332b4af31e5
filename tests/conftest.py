"""Test isolation for every run: see catchwater_msgs_py.testing for the helpers."""

pytest_plugins = ["catchwater_msgs_py.testing"]
