"""Processes the tests start, each run as a script (``python tests/peers/NAME.py``), and what the tests share
with them (``from peers import samples``: tests/ is on ``sys.path`` under pytest, see tests/conftest.py)."""
