# skirt_ros: two commands on a fresh machine.
#   make demo   set up .venv (if needed) and run the demo
#   make test   set up .venv (if needed) and run the whole test suite
# Each setup step leaves a stamp in .venv/, so a second run redoes only what
# changed: requirements.txt -> pip install; msg_defs/ -> cmake build of
# skirt_msgs; setup.py/setup.cfg/package.xml -> editable install of skirt_ros;
# skirt_ros/core/*.py -> compile of the numba kernels into numba's cache.

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

PYTHON_BASE ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
PIP := $(VPY) -m pip --disable-pip-version-check
BUILD := build
ABS := $(abspath .)
MSG_SRCS := $(wildcard msg_defs/msg/*.msg) msg_defs/package.xml msg_defs/CMakeLists.txt

STAMP_VENV := $(VENV)/.stamp-venv
STAMP_REQ := $(VENV)/.stamp-requirements
STAMP_MSGS := $(VENV)/.stamp-skirt-msgs
STAMP_PKG := $(VENV)/.stamp-skirt-ros
STAMP_JIT := $(VENV)/.stamp-kernels

.PHONY: help setup demo test browser clean distclean

help:
	@echo "make demo       set up .venv and run the demo (.venv/bin/skirt demo)"
	@echo "make test       set up .venv and run the whole test suite"
	@echo "make setup      only set up .venv (requirements, skirt_msgs, skirt_ros, kernels)"
	@echo "make clean      remove build/ (keeps .venv)"
	@echo "make distclean  remove build/ and .venv"

setup: $(STAMP_JIT)

demo: setup
	@if [ ! -x $(VENV)/bin/skirt ]; then \
	  echo "make demo: $(VENV)/bin/skirt is missing; run 'make setup' and check setup.py's" \
	       "console_scripts" >&2; exit 1; fi
	@if ! $(VENV)/bin/skirt demo --help >/dev/null 2>&1; then \
	  echo "make demo: '$(VENV)/bin/skirt demo' is not available yet (skirt_ros/cli/main.py" \
	       "must provide a 'demo' subcommand); output of 'skirt demo --help':" >&2; \
	  $(VENV)/bin/skirt demo --help >&2 || true; exit 1; fi
	$(VENV)/bin/skirt demo

test: setup browser
	$(VPY) -m pytest -q test

# Debian's chromium for the Rerun web-viewer test (skipped, with the reason, without it).
browser:
	@if [ -x /usr/lib/chromium/chromium ]; then :; \
	elif command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
	  echo "make: installing Debian's chromium for the Rerun web-viewer test"; \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	    apt-get install -y -qq --no-install-recommends chromium >/dev/null; } || \
	  echo "make: installing chromium failed; the browser test will be skipped" >&2; \
	else echo "make: no chromium (as root: apt-get install -y chromium);" \
	  "the browser test will be skipped" >&2; fi

# 1. The virtual environment itself (never recreated when it exists).
$(STAMP_VENV):
	@command -v $(PYTHON_BASE) >/dev/null || { echo "make: $(PYTHON_BASE) not found;" \
	  "install Python 3.11 (Debian 12: apt-get install -y python3 python3-venv python3-dev)" >&2; \
	  exit 1; }
	@$(PYTHON_BASE) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || { \
	  echo "make: the ros-jazzy-* wheels need CPython 3.11; $(PYTHON_BASE) is" \
	  "$$($(PYTHON_BASE) --version 2>&1); set PYTHON_BASE=python3.11" >&2; exit 1; }
	@if [ ! -x $(VPY) ]; then \
	  echo "make: creating $(VENV)"; \
	  $(PYTHON_BASE) -m venv $(VENV) || { echo "make: 'python3 -m venv' failed; on Debian:" \
	    "apt-get install -y python3-venv" >&2; exit 1; }; fi
	@# Keep colcon and ament's linters out of the venv (it holds share/skirt_msgs).
	@touch $(VENV)/COLCON_IGNORE $(VENV)/AMENT_IGNORE
	@touch $@

# 2. Pinned requirements, reinstalled when requirements.txt changes.
$(STAMP_REQ): requirements.txt $(STAMP_VENV)
	@echo "make: installing requirements.txt into $(VENV)"
	@$(PIP) install -q -r requirements.txt || { echo "make: pip install -r requirements.txt" \
	  "failed (see above); check the network to PyPI and the pins in requirements.txt" >&2; \
	  exit 1; }
	@touch $@

# 3. skirt_msgs: cmake + rosidl into the venv, rebuilt when msg_defs/ changes
#    or the requirements (and so the generators) were reinstalled.
$(STAMP_MSGS): $(MSG_SRCS) $(STAMP_REQ) tools/fix_cmake_paths.py
	@for tool in cmake g++ make; do command -v $$tool >/dev/null || { \
	  echo "make: '$$tool' not found; the skirt_msgs build needs cmake and a C/C++ compiler:" \
	  "apt-get install -y cmake g++ make" >&2; exit 1; }; done
	@$(VPY) tools/fix_cmake_paths.py $(VENV)
	@echo "make: building skirt_msgs (msg_defs/) into $(VENV)"
	@AMENT_PREFIX_PATH=$(ABS)/$(VENV) cmake -S msg_defs -B $(BUILD)/msg_defs \
	  -DCMAKE_PREFIX_PATH=$(ABS)/$(VENV) -DCMAKE_INSTALL_PREFIX=$(ABS)/$(VENV) \
	  -DPython3_EXECUTABLE=$(ABS)/$(VPY) -DBUILD_TESTING=OFF \
	  > $(BUILD)/msg_defs-configure.log 2>&1 || { \
	  echo "make: cmake configure of msg_defs failed; last lines of" \
	  "$(BUILD)/msg_defs-configure.log:" >&2; tail -n 30 $(BUILD)/msg_defs-configure.log >&2; \
	  exit 1; }
	@AMENT_PREFIX_PATH=$(ABS)/$(VENV) cmake --build $(BUILD)/msg_defs -j2 \
	  > $(BUILD)/msg_defs-build.log 2>&1 || { \
	  echo "make: build of msg_defs failed; last lines of $(BUILD)/msg_defs-build.log:" >&2; \
	  tail -n 30 $(BUILD)/msg_defs-build.log >&2; exit 1; }
	@cmake --install $(BUILD)/msg_defs > $(BUILD)/msg_defs-install.log 2>&1 || { \
	  echo "make: install of msg_defs failed; see $(BUILD)/msg_defs-install.log" >&2; exit 1; }
	@$(VPY) -c 'from skirt_msgs.msg import CrankAngle, CycleSummary, FilmField, SkirtState' \
	  || { echo "make: skirt_msgs was built but does not import in $(VENV)" >&2; exit 1; }
	@echo "make: skirt_msgs installed"
	@touch $@

$(STAMP_MSGS): | $(BUILD)
$(BUILD):
	@mkdir -p $(BUILD) && touch $(BUILD)/COLCON_IGNORE $(BUILD)/AMENT_IGNORE

# 4. skirt_ros itself, editable, so the source tree is what runs
#    (after skirt_msgs, but a message rebuild alone does not reinstall it).
$(STAMP_PKG): setup.py setup.cfg package.xml resource/skirt_ros $(wildcard config/*.yaml) \
		$(wildcard config/*.xml) \
		| $(STAMP_MSGS)
	@echo "make: installing skirt_ros (editable) into $(VENV)"
	@$(PIP) install -q --no-deps --no-build-isolation -e . || { echo "make: editable install" \
	  "of skirt_ros failed (see above); check setup.py" >&2; exit 1; }
	@# An editable install skips setup.py's data_files: link them into the venv's
	@# share/ so ament_index finds skirt_ros, its package.xml and config/ as installed.
	@mkdir -p $(VENV)/share/ament_index/resource_index/packages $(VENV)/share/skirt_ros/config
	@ln -sf $(ABS)/resource/skirt_ros $(VENV)/share/ament_index/resource_index/packages/skirt_ros
	@ln -sf $(ABS)/package.xml $(VENV)/share/skirt_ros/package.xml
	@find $(VENV)/share/skirt_ros/config -type l -delete
	@for f in config/*.yaml config/*.xml; do ln -sf $(ABS)/$$f $(VENV)/share/skirt_ros/config/; done
	@touch $@

# 5. The numba kernels, compiled once into their on-disk cache (about 2 min from
#    nothing), so no node or test compiles them, and no two processes at once.
#    numba invalidates a cache only when its own file changes, not when a kernel it
#    calls does, so every change under core/ clears them all first.
$(STAMP_JIT): $(wildcard skirt_ros/core/*.py) $(STAMP_PKG)
	@echo "make: compiling the numba kernels (about 2 min)"
	@find skirt_ros -name '*.nbi' -delete -o -name '*.nbc' -delete
	@$(VPY) -m skirt_ros.core.compile_kernels || { echo "make: compiling the numba" \
	  "kernels failed (see above)" >&2; exit 1; }
	@touch $@

clean:
	rm -rf $(BUILD) *.egg-info

distclean: clean
	rm -rf $(VENV)
