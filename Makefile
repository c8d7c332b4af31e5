# The two commands of README.md: `make demo` and `make test`. Both bootstrap on first use.
.PHONY: demo test lint format bootstrap browser clean

PY := .venv/bin/python
# The suite runs on two workers (pytest-xdist): the cpu_heavy tests (a sim in the rain, a whole game, a browser)
# one at a time on one of them, everything else on the other (tests/conftest.py). TEST_WORKERS=0 runs it in one
# process, as `make test TEST_WORKERS=0 ARGS=tests/test_rules.py` is handy for a single file.
TEST_WORKERS ?= 2

bootstrap:
	@scripts/bootstrap.sh

demo: bootstrap
	@.venv/bin/catchwater demo $(ARGS)

test: bootstrap
	@scripts/ensure-system-packages.sh
	@$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup $(ARGS)

lint: bootstrap
	@.venv/bin/ruff check .
	@.venv/bin/ruff format --check .

format: bootstrap
	@.venv/bin/ruff check --fix .
	@.venv/bin/ruff format .

clean:
	rm -rf .venv build
