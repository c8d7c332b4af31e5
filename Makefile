# The two commands of README.md: `make demo` and `make test`. Both bootstrap on first use.
.PHONY: demo test lint format bootstrap browser clean

PY := .venv/bin/python

bootstrap:
	@scripts/bootstrap.sh

demo: bootstrap
	@.venv/bin/catchwater demo $(ARGS)

test: bootstrap
	@scripts/ensure-system-packages.sh
	@$(PY) -m pytest $(ARGS)

lint: bootstrap
	@.venv/bin/ruff check .
	@.venv/bin/ruff format --check .

format: bootstrap
	@.venv/bin/ruff check --fix .
	@.venv/bin/ruff format .

clean:
	rm -rf .venv build
