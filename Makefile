# xsarm_twist: every target bootstraps what it needs into .venv on first use.
#   make demo    run the embedded PX100 through the handout dance and print the error table
#   make test    run the test suite (what CI runs)
#   make bench   measure speed against Pinocchio and modern_robotics, and make demo itself; writes
#                runs/bench/results.json (PUBLISH=1 also rewrites docs/performance.md)
#                (ONLY=dances: only the twist dances on the hardware profile, merged into it; ONLY=grade:
#                only `xsarm-twist grade`, live and on ten bags)
#   make lint    ruff with a Python 3.10 target, and a python3.10 syntax check where one exists
#   make clean   remove .venv and build leftovers

SHELL := /bin/bash
.DEFAULT_GOAL := help

# The ROS 2 wheels on PyPI are built for CPython 3.11.
PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.stamps
REQS   := requirements/ros.txt requirements/runtime.txt requirements/test.txt

# DDS stays on this machine, and each run gets its own domain unless the caller chose one.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( ($$$$ % 200) + 1 )))
export PIP_DISABLE_PIP_VERSION_CHECK := 1
export PYTHONDONTWRITEBYTECODE := 1

DEMO_ARGS ?= --fast --out runs/demo
TEST_ARGS ?=

# Python 3.10 (ROS 2 Humble's) for the compatibility run; empty if this machine has none.
PY310  ?= $(firstword $(foreach p,$(wildcard $(HOME)/.pyenv/versions/3.10*/bin/python3.10) /usr/bin/python3.10 /usr/local/bin/python3.10,$(if $(wildcard $(p)),$(p))))
VENV310 ?= .venv310

.PHONY: help env demo test test-py310 bench lint clean

help:
	@echo "make demo   - run the PX100 dance on the embedded simulator and print the error table"
	@echo "make test   - run the tests (bootstraps .venv on first use)"
	@echo "make test-py310 - core and sim tests on Python 3.10 with Humble's numpy 1.21 (if a 3.10 exists)"
	@echo "make bench  - benchmarks; writes runs/bench/results.json (PUBLISH=1: also docs/performance.md)"
	@echo "make lint   - ruff (py310 target) and a Python 3.10 syntax check"
	@echo "make clean  - remove .venv"

$(STAMP)/venv:
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found. The ROS 2 wheels need CPython 3.11: install python3.11 (Debian 12: apt-get install -y python3.11 python3.11-venv) or run make PYTHON=/path/to/python3.11"; exit 1; }
	@echo "[1/5] creating $(VENV) with $$($(PYTHON) --version)"
	@$(PYTHON) -m venv $(VENV) || { echo "error: venv creation failed; on Debian install it with: apt-get install -y python3.11-venv"; exit 1; }
	@mkdir -p $(STAMP) && touch $@

$(STAMP)/reqs: $(STAMP)/venv $(REQS)
	@echo "[2/5] installing pinned dependencies (ROS 2 wheels, numpy, test oracles) - first time takes a few minutes"
	@$(PY) -m pip install -q -r requirements/ros.txt -r requirements/runtime.txt -r requirements/test.txt 2>&1 | grep -v "^WARNING: Location" || true
	@$(PY) -c "import rclpy, numpy, yaml, mcap, pinocchio" || { echo "error: dependency install failed (see pip output above)"; exit 1; }
	@touch $@

$(STAMP)/interfaces: $(STAMP)/reqs tools/build_interfaces.py $(shell find interfaces -type f)
	@echo "[3/5] message packages: tf2_msgs, interbotix_xs_msgs"
	@$(PY) tools/build_interfaces.py
	@touch $@

# The embedded tf2_ros/tf2_py (compat/tf2_ros), only where no real tf2_ros imports (docs/environment.md).
$(STAMP)/tf2_ros: $(STAMP)/interfaces tools/install_tf2_ros.py $(shell find compat -type f -not -path '*/__pycache__/*' -not -path '*/build/*' -not -path '*.egg-info*')
	@echo "[4/5] tf2_ros: the real one if importable, else the embedded one"
	@$(PY) tools/install_tf2_ros.py
	@touch $@

$(STAMP)/package: $(STAMP)/interfaces setup.py setup.cfg package.xml
	@echo "[5/5] installing xsarm_twist (editable)"
	@$(PY) -m pip install -q --no-deps --no-build-isolation -e . 2>&1 | grep -v "^WARNING: Location" || true
	@cd /tmp && $(abspath $(PY)) -c "import xsarm_twist" || { echo "error: editable install of xsarm_twist failed (see pip output above)"; exit 1; }
	@touch $@

env: $(STAMP)/tf2_ros $(STAMP)/package
	@echo "environment ready: $(VENV) (ROS_DOMAIN_ID=$(ROS_DOMAIN_ID), discovery $(ROS_AUTOMATIC_DISCOVERY_RANGE))"

demo: env
	@$(VENV)/bin/xsarm-twist demo $(DEMO_ARGS)

test: env
	@$(PY) -m pytest $(TEST_ARGS)

$(VENV310)/.stamp: requirements/py310-compat.txt
	@echo "[py310] creating $(VENV310) with $(PY310) and Humble's numpy/scipy"
	@$(PY310) -m venv $(VENV310)
	@$(VENV310)/bin/python -m pip install -q -r requirements/py310-compat.txt 2>&1 | grep -v "^WARNING: Location" || true
	@$(VENV310)/bin/python -c "import numpy, scipy, yaml, pytest" || { echo "error: py310 dependency install failed"; exit 1; }
	@touch $@

test-py310:
	@if [ -z "$(PY310)" ]; then echo "test-py310: no Python 3.10 on this machine: skipped"; else \
	  $(MAKE) --no-print-directory $(VENV310)/.stamp && \
	  PYTHONPATH=$(CURDIR) $(VENV310)/bin/python -m pytest -p no:cacheprovider tests/core tests/sim \
	    --deselect tests/core/test_imports_without_ros.py::test_core_sim_analysis_import_without_ros; fi

bench: env
	@$(PY) bench/run.py $(if $(PUBLISH),--publish) $(if $(ONLY),--only $(ONLY))

lint: env
	@$(VENV)/bin/ruff check xsarm_twist tests bench tools compat
	@$(PY) -m pytest -q tests/test_py310_syntax.py

clean:
	rm -rf $(VENV) $(VENV310) build *.egg-info
