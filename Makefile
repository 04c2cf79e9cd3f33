# Two commands do all the set-up on a fresh machine with Python 3.11:
#   make run    the main job        make test    the test suite
# and for the inner loop: make test-fast (the ROS-free tests, no nodes), make lint.
# Both depend on `make venv`, which builds .venv/ once and reinstalls the package when a
# source file changed. The package is installed as a wheel (not editable), so .venv is a
# ROS-style prefix: lib/friction_servo_ros/<exe>, share/friction_servo_ros/, the ament index.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
SOURCES := setup.py setup.cfg package.xml resource/friction_servo_ros \
	$(shell find friction_servo_ros config launch -type f \( -name '*.py' -o -name '*.yaml' -o -name '*.urdf' -o -name '*.json' \) 2>/dev/null)

.PHONY: venv run test test-fast lint docs docs-check colcon mutants bench bench-ros bench-joints bench-arm \
	bench-robustness \
	bench-wall bench-late-joiner clean

venv: $(VENV)/.installed

$(VENV)/.requirements: requirements.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	touch $@

# The old install goes first, with the numba cache beside its sources: numba unpickles a stale
# cache index before it checks the stamp, and fails on a class the new sources no longer have.
$(VENV)/.installed: $(VENV)/.requirements $(SOURCES)
	rm -rf build $(VENV)/lib/python*/site-packages/friction_servo_ros
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
		--force-reinstall .
	touch $@

# The main job: the paper's RBF case through the ROS nodes, recorded to runs/ and analysed.
run: venv
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST $(BIN)/experiment

# Two workers (pytest-xdist; the tests of a module that shares a fixture's runs on one of them,
# its xdist_group), then, alone, the tests that measure against the wall clock or a throughput.
# Not three, though two keep this 2-core machine only 69 % busy: with three, a composed
# lockstep run once went 0.5 s without a command and its plant coasted (command_timeout).
PARALLEL := -n 2 --dist loadgroup

# Each stage prints its slowest tests: CI's time is a target (doc/benchmarks.md).
test: venv
	$(BIN)/pytest -q $(PARALLEL) --durations=25 -m "not serial" test
	$(BIN)/pytest -q --durations=10 -m serial test

# The tests that start no node (the ``ros`` marker, test/conftest.py), lint included.
test-fast: venv
	$(BIN)/pytest -q $(PARALLEL) -m "not ros and not slow" test

lint: venv
	$(BIN)/ruff check .
	$(BIN)/mypy

# The manual, built by rosdoc2 as index.ros.org builds a package's documentation (offline, no
# intersphinx); any Sphinx warning fails it. test/test_docs.py does the same in the suite.
docs: venv
	$(BIN)/python test/test_docs.py build-docs

# The manual as a reader sees it: four pages rendered in headless Chromium at 1280 px (figures
# loaded, tables there and none wider than the column); screenshots in build-docs/check/.
# Needs Debian's chromium (apt-get install chromium).
docs-check: venv
	$(BIN)/python test/docs_check.py build-docs/check

# The package built and tested as a ROS 2 workspace on Ubuntu 24.04 does (colcon from PyPI,
# Ubuntu's numerics, no numba): .ci/colcon-check.
COLCON_VENV := .colcon/venv
PINOCCHIO := '^(pin|libpinocchio|eigenpy|coal|libcoal|cmeel(-[a-z0-9-]+)?)=='

$(COLCON_VENV)/.installed: requirements.txt .ci/colcon-requirements.txt
	test -x $(COLCON_VENV)/bin/python || $(PYTHON) -m venv $(COLCON_VENV)
	grep -vE '^(setuptools|numba|llvmlite|numpy|scipy|matplotlib|PyYAML|pyarrow)==' requirements.txt \
		| grep -vE '^(pytest|pytest-xdist|execnet)==' | grep -vE $(PINOCCHIO) > .colcon/ros-requirements.txt
	grep -E $(PINOCCHIO) requirements.txt > .colcon/pinocchio-requirements.txt
	$(COLCON_VENV)/bin/python -m pip install --quiet --disable-pip-version-check \
		-r .ci/colcon-requirements.txt -r .colcon/ros-requirements.txt
	# Pinocchio's PyPI wheels declare numpy >= 2 (cmeel-boost) yet, built against NumPy 2, run
	# on Ubuntu's 1.26: installed without their declared dependencies. A ROS install has
	# ros-<distro>-pinocchio from rosdep instead.
	$(COLCON_VENV)/bin/python -m pip install --quiet --disable-pip-version-check --no-deps \
		-r .colcon/pinocchio-requirements.txt
	touch $@

colcon: $(COLCON_VENV)/.installed
	bash .ci/colcon-check

# Small bugs planted one at a time in a scratch copy of the package; the ROS-free tests must catch each.
mutants: venv
	$(BIN)/python test/mutants.py

bench: venv
	$(BIN)/python test/benchmark_core.py

bench-ros: venv
	$(BIN)/python test/benchmark_lockstep.py --seconds 10

# The robustness study's runs/s in one process and on 1 and 2 Dask workers, and the full target study.
bench-joints: venv
	$(BIN)/python test/benchmark_joints.py

# The UR5 offline (target: a 5 s run in 1 s), and its lockstep cycle against six axes' (1.5x).
bench-arm: venv
	$(BIN)/python test/benchmark_arm.py

# Every shipped single-axis config on the wall clock, 10 runs of 20 s each (some 45 min), against
# lockstep at the loop delay measured.
bench-wall: venv
	$(BIN)/python test/benchmark_wall_clock.py

# A viewer started during a wall-clock run: the plant's command gaps over shared memory and over
# UDP only, 15 runs of 10 s each (some 10 min).
bench-late-joiner: venv
	$(BIN)/python test/benchmark_late_joiner.py

bench-robustness: venv
	$(BIN)/python test/benchmark_robustness.py --full

clean:
	rm -rf $(VENV) .colcon build build-docs *.egg-info
