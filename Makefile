# The README's two commands: `make demo` (the main job) and `make test` (every test, slow ones included).
# Both set up what they need first (docker/setup.sh, idempotent).
.PHONY: setup demo test lint
VENV := .venv

setup:
	@bash docker/setup.sh

demo: setup
	$(VENV)/bin/binpick demo

test: setup
	$(VENV)/bin/ruff check cli common services sim tests
	$(VENV)/bin/python -m pytest -q

lint: setup
	$(VENV)/bin/ruff check cli common services sim tests
