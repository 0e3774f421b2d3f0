# The usual targets. `make install test` is what CI runs (through .ci/run).
PY ?= .venv/bin/python
VENV ?= .venv

.PHONY: install test test-fast lint typecheck docs bench serve clean check

$(VENV)/bin/python:
	python3 -m venv $(VENV)

install: $(VENV)/bin/python
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test]"

test:
	$(PY) -m pytest -q -n 2

# the inner loop: no simulator, gateway or other process (at most 90 s)
test-fast:
	$(PY) -m pytest -q -m "not slow"

lint:
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	PYTHONPATH=$(CURDIR) $(VENV)/bin/lint-imports

typecheck:
	$(PY) -m mypy

check: lint typecheck test

docs:
	$(PY) docs/rulings.py
	$(PY) -m tests.document
	$(PY) -m schemas.docs > docs/interface.md
	$(PY) -m gateway.ros2.idl ros2
	rm -rf docs/schema && $(PY) -m cli.main schema --all --out docs/schema

bench:
	$(PY) bench/codec.py
	$(PY) bench/transport.py
	$(PY) bench/control.py
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=42 $(PY) bench/ros2_bridge.py

serve:
	$(VENV)/bin/rgw sim

clean:
	rm -rf build dist *.egg-info .pytest_cache .mypy_cache .ruff_cache
