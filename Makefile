# The usual targets. `make install test` is what CI runs (through .ci/run).
PY ?= .venv/bin/python
VENV ?= .venv

.PHONY: install test test-fast lint typecheck docs bench serve clean check lerobot-check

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

# lerobot itself against robot-gateway (docs/lerobot.md; not in .ci/run: it installs
# lerobot and torch, several GB, into a Python 3.12 venv of its own)
LEROBOT_VENV ?= .venv-lerobot
PY312 ?= $(firstword $(wildcard $(HOME)/.pyenv/versions/3.12*/bin/python3.12) python3.12)
LEROBOT_PORT ?= 7461
lerobot-check:
	test -x $(LEROBOT_VENV)/bin/python || $(PY312) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/pip install -q "lerobot[dataset]>=0.6" -e ".[demo]" -e lerobot_robot_rgw
	rm -rf /tmp/rgw-lerobot-check && mkdir -p /tmp/rgw-lerobot-check
	$(VENV)/bin/rgw serve --backend mujoco -o scene=grasp -o end_effector=grippers \
	  -o navigation=false --listen tcp/127.0.0.1:$(LEROBOT_PORT) \
	  --state-dir /tmp/rgw-lerobot-check/sim & \
	  SIM=$$!; trap "kill $$SIM" EXIT; \
	  for i in $$(seq 120); do $(VENV)/bin/rgw info -e tcp/127.0.0.1:$(LEROBOT_PORT) \
	    >/dev/null 2>&1 && break; sleep 1; done; \
	  $(VENV)/bin/rgw demo script grasp /tmp/rgw-lerobot-check/ds --episodes 3 \
	    -e tcp/127.0.0.1:$(LEROBOT_PORT) --timeout 60 && \
	  $(PY) -c "from gateway.demo.grasp import HOME_Q, box_pose; import json, dataclasses; \
	    print(json.dumps({'box': dataclasses.asdict(box_pose(0, 0)), \
	    'home_right': HOME_Q[13:20].tolist()}))" \
	    > /tmp/rgw-lerobot-check/ds/meta/rgw_check_box.json && \
	  $(LEROBOT_VENV)/bin/python lerobot_robot_rgw/check.py /tmp/rgw-lerobot-check/ds \
	    tcp/127.0.0.1:$(LEROBOT_PORT)

clean:
	rm -rf build dist *.egg-info .pytest_cache .mypy_cache .ruff_cache
