#!/usr/bin/env bash
# The suite, as `make test` runs it: everything but the `solo` tests on TEST_WORKERS pytest-xdist workers (the
# cpu_heavy ones one at a time on one of them: tests/conftest.py), then the `solo` tests in one process with
# the machine to themselves (a live web viewer judged against the game it watches needs every core).
# Arguments go to both runs; a second run that selects nothing (ARGS naming other tests) is not a failure.
set -uo pipefail
py=.venv/bin/python
workers=${TEST_WORKERS:-2}
"$py" -m pytest -n "$workers" --dist loadgroup -m "not solo" "$@" || exit $?
"$py" -m pytest -m solo "$@"
rc=$?
[ "$rc" -eq 5 ] && rc=0  # no solo test among those named
exit "$rc"
