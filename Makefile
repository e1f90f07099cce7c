# Two entry points: `make demo` and `make test`. Both create .venv when missing.
PYTHON ?= python3
VENV   := .venv
# the ROS 2 node's tests run in an environment of their own: ROS 1 (Debian) and ROS 2 (PyPI
# wheels) message packages share Python names
VENV2  := .venv-ros2
PY     := $(VENV)/bin/python
PIP    := $(VENV)/bin/pip
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache

.PHONY: demo test install install-test system-deps bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip

$(VENV)/.installed: pyproject.toml | $(PY)
	$(PIP) install -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(PY)
	$(PIP) install -e ".[test,bench]"
	touch $@ $(VENV)/.installed

$(VENV2)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV2)
	$(VENV2)/bin/pip install --upgrade pip
	$(VENV2)/bin/pip install -e ".[ros2]"
	touch $@

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

# ROS 1 master and rospy for the ROS node tests, chromium for the report test (apt, when root
# or passwordless sudo)
system-deps:
	@bash tools/install_ros1.sh
	@bash tools/install_browser.sh

demo: $(VENV)/.installed
	$(VENV)/bin/hybridfocus demo --out demo_out

test: $(VENV)/.installed-test $(VENV2)/.installed system-deps
	$(PY) -m pytest -q -p no:cacheprovider tests

bench: $(VENV)/.installed-test
	@for b in bench/[!_]*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) $(VENV2) .numba_cache demo_out
