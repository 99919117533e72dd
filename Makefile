# SRL control workspace: one-step set-up, build, tests and the demo.
#
#   make demo   set up (if needed), build, run the main job on bundled defaults
#   make test   set up (if needed), build, style check + all tests
#
# Set-up creates .venv from requirements.txt (ROS 2 Jazzy wheels from PyPI), makes the
# wheels' exported CMake paths resolve, and colcon-builds src/ into install/. Every step is
# stamped, so a second run with nothing changed takes seconds.

SHELL := /bin/bash
.SHELLFLAGS := -e -o pipefail -c
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV := .venv
VENV_STAMP := $(VENV)/.requirements.stamp
BUILD_STAMP := install/.colcon-build.stamp
SRC_FILES := $(shell find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc' 2>/dev/null)
PYTEST_ARGS ?=

# The ROS 2 wheels install into the venv prefix: ament and CMake find them there.
VENV_ENV := source $(VENV)/bin/activate && export AMENT_PREFIX_PATH="$$VIRTUAL_ENV" CMAKE_PREFIX_PATH="$$VIRTUAL_ENV" RMW_IMPLEMENTATION=rmw_fastrtps_cpp
WS_ENV := $(VENV_ENV) && source install/setup.bash

.PHONY: help setup build test lint demo bench clean distclean

help:
	@echo "make demo    run the main job on bundled defaults (does all set-up itself)"
	@echo "make test    style check and all tests (does all set-up itself)"
	@echo "make setup   only create .venv and build the workspace"
	@echo "make bench   run the benchmarks in bench/"
	@echo "make clean   remove build/, install/ and log/ (distclean also removes .venv)"

setup: $(BUILD_STAMP)

$(VENV_STAMP): requirements.txt tools/fix_wheel_cmake_paths.py tools/ensure_system_deps.sh
	tools/ensure_system_deps.sh $(PYTHON)
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(VENV)/bin/python tools/fix_wheel_cmake_paths.py
	touch $@

$(BUILD_STAMP): $(VENV_STAMP) $(SRC_FILES)
	$(VENV_ENV) && colcon build --symlink-install \
	  --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$$VIRTUAL_ENV/bin/python"
	touch $@

build: $(BUILD_STAMP)

lint: $(VENV_STAMP)
	$(VENV)/bin/ruff check .

test: $(BUILD_STAMP)
	$(WS_ENV) && python -m pytest $(PYTEST_ARGS)

demo: $(BUILD_STAMP)
	$(WS_ENV) && python -m srl_bringup demo

bench: $(BUILD_STAMP)
	$(WS_ENV) && python bench/run.py

clean:
	rm -rf build install log

distclean: clean
	rm -rf $(VENV)
