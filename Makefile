# Two commands for a fresh machine with only Python 3.11 or 3.12:
#   make run    start the virtual gyro (creates .venv and installs what running needs on
#               first use: requirements.txt)
#   make test   run the whole test suite (adds the extras and the test tools to the same .venv
#               on first use: requirements-extras.txt, requirements-test.txt)
#   make extras add the package's extras (allan, campaigns, plots) to the venv of make run
#   make docs   build the documentation site with rosdoc2 (as docs.ros.org does) into
#               build/docs and print the page to open
# Anything else here is a helper of those two.

# pip --no-compile: Python compiles a module when it is first imported, so the start does not
# wait for every installed file's bytecode (about 9 s and 70 MB of the runtime install).
# tools/link_identical_files.py: the ROS wheels each carry a copy of the same libraries (about
# 60 MB of the runtime install); identical files become hard links of one.
VENV := .venv
STAMP := $(VENV)/.installed
EXTRAS_STAMP := $(VENV)/.installed-extras
TEST_STAMP := $(VENV)/.installed-test
CHROMIUM_HELP := test/test_rosdoc2.py needs Chromium: as root, apt-get update && apt-get install \
	-y chromium
# The first Python 3.11 or 3.12 found (the ROS 2 Jazzy wheels exist for those).
PYTHON ?= $(shell for p in python3.12 python3.11 python3; do \
	  $$p -c 'import sys; sys.exit(sys.version_info[:2] not in ((3, 11), (3, 12)))' \
	  2>/dev/null && { echo $$p; break; }; done)

.PHONY: run test bench stress venv extras test-venv docs clean

venv: $(STAMP)

extras: $(EXTRAS_STAMP)

test-venv: $(TEST_STAMP)

$(STAMP): requirements.txt setup.py package.xml
	@test -n "$(PYTHON)" || { echo 'error: need Python 3.11 or 3.12 on PATH (python3.12, \
	python3.11 or python3)'; exit 1; }
	@echo "Creating $(VENV) with $(PYTHON) and installing what running needs..."
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip
	$(VENV)/bin/python -m pip install --quiet --no-compile -r requirements.txt
	$(VENV)/bin/python -m pip install --quiet --no-deps -e .
	$(VENV)/bin/python tools/link_identical_files.py $(VENV)
	@touch $(STAMP)

$(EXTRAS_STAMP): $(STAMP) requirements-extras.txt
	@echo "Adding the extras to $(VENV) (requirements-extras.txt)..."
	$(VENV)/bin/python -m pip install --quiet --no-compile -r requirements-extras.txt
	@touch $(EXTRAS_STAMP)

$(TEST_STAMP): $(EXTRAS_STAMP) requirements-test.txt
	@echo "Adding the test tools to $(VENV) (requirements-test.txt)..."
	$(VENV)/bin/python -m pip install --quiet --no-compile -r requirements-test.txt
	@# test/test_rosdoc2.py checks the documentation site in a real browser: Debian's
	@# Chromium (CI runs as root; elsewhere, install it as root the same way).
	@command -v chromium > /dev/null || { echo 'Installing Chromium (apt-get install chromium)...'; \
	  apt-get update -q > /dev/null && apt-get install -y -q chromium > /dev/null; } || \
	  { echo 'error: $(CHROMIUM_HELP)'; exit 1; }
	@# The tests start hundreds of interpreters: where PYTHONDONTWRITEBYTECODE is set, each
	@# compiled numpy, scipy and rclpy from source again (a campaign's start took 7.6 s, not
	@# 2.7 s). Compiled once here, in about 20 s.
	$(VENV)/bin/python -m compileall -q -j 0 $(VENV)/lib > /dev/null
	@touch $(TEST_STAMP)

run: $(STAMP)
	@echo 'Starting the virtual gyro at 100 Hz (config/quat_ref.yaml); stop it with Ctrl-C.'
	$(VENV)/bin/virtual_gyro --ros-args --params-file config/quat_ref.yaml

test: $(TEST_STAMP)
	$(VENV)/bin/python -m pytest

# Not part of test: the modules that start ROS nodes or processes, N runs together (every
# other one under a CPU burner), and each test's failure count (tools/stress.py --help).
N ?= 10
stress: $(TEST_STAMP)
	$(VENV)/bin/python tools/stress.py --runs $(N)

# A new site each time (rosdoc2 leaves the files of a previous build in place).
DOCS := build/docs
docs: $(TEST_STAMP)
	rm -rf $(DOCS)
	$(VENV)/bin/python tools/build_docs.py $(DOCS)

bench: $(EXTRAS_STAMP)
	@for script in bench/*.py; do echo "== $$script"; $(VENV)/bin/python $$script || exit 1; done

clean:
	rm -rf $(VENV) build install log .pytest_cache
