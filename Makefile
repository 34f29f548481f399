# ppf_tma: venv with ROS 2 (Jazzy or Kilted) from PyPI wheels + our interfaces (ppf_tma_msgs).
# `make setup` builds .venv once; it is a no-op until an input of the stamp changes.

PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
STAMP  := $(VENV)/.setup-stamp
LAYOUT_STAMP := $(VENV)/.layout-stamp

# The ROS 2 distribution of the venv, from its PyPI wheels (requirements-$(ROS_DISTRO).txt):
# jazzy (the default: the LTS, supported to May 2029, what most robots run) or kilted (the
# short-term release).  The venv records its distribution ($(VENV)/ros-distro); without
# ROS_DISTRO every target keeps the recorded one, and `make setup ROS_DISTRO=kilted` rebuilds
# the venv from Kilted's wheels (a venv of another distribution is removed first: the wheels of
# two distributions do not mix).  A second venv side by side: VENV=.venv-kilted ROS_DISTRO=kilted.
ROS_DISTROS := jazzy kilted
DEFAULT_ROS_DISTRO := jazzy
DISTRO_RECORD := $(VENV)/ros-distro
VENV_DISTRO := $(shell cat $(DISTRO_RECORD) 2>/dev/null)
ifeq ($(origin ROS_DISTRO),undefined)
ROS_DISTRO := $(or $(VENV_DISTRO),$(DEFAULT_ROS_DISTRO))
endif
ifeq ($(filter $(ROS_DISTRO),$(ROS_DISTROS)),)
$(error ROS_DISTRO=$(ROS_DISTRO) (from the $(origin ROS_DISTRO)) is not supported: the venv is \
  built from the PyPI wheels of one of: $(ROS_DISTROS) (e.g. make setup ROS_DISTRO=jazzy; a \
  sourced ROS 2 install sets ROS_DISTRO: unset it, or give ROS_DISTRO= on the command line))
endif
ROS_REQUIREMENTS := requirements-$(ROS_DISTRO).txt

# DDS environment of every recipe: discovery on this machine only (ROS_LOCALHOST_ONLY is
# deprecated) and the Fast DDS profile that binds the transports to 127.0.0.1.
ROS_DOMAIN_ID ?= 42
ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
RMW_IMPLEMENTATION ?= rmw_fastrtps_cpp
AMENT_PREFIX_PATH := $(abspath $(VENV))
LOOPBACK_PROFILE := $(abspath ppf_tma/interface/fastdds_loopback.xml)
export ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE RMW_IMPLEMENTATION AMENT_PREFIX_PATH
# The variable its Fast DDS reads the profile from: 2.x (Jazzy) the old name only, 3.x
# (Kilted) the new one, and Kilted warns at every node start when the old one is set.
PROFILE_VARIABLE_jazzy := FASTRTPS_DEFAULT_PROFILES_FILE
PROFILE_VARIABLE_kilted := FASTDDS_DEFAULT_PROFILES_FILE
$(PROFILE_VARIABLE_$(ROS_DISTRO)) := $(LOOPBACK_PROFILE)
export $(PROFILE_VARIABLE_$(ROS_DISTRO))
unexport $(filter-out $(PROFILE_VARIABLE_$(ROS_DISTRO)),$(PROFILE_VARIABLE_jazzy) \
	$(PROFILE_VARIABLE_kilted))
# A guard inherited from some other venv's python would stop ours from bootstrapping
# (ros_wheels_bootstrapper.pth of the ROS wheels; no public tracker found: tools/ROS_NOTES.md).
unexport _ROS_WHEELS_BOOTSTRAP_COMPLETE ROS_LOCALHOST_ONLY ROS_STATIC_PEERS

SETUP_INPUTS := requirements.txt $(ROS_REQUIREMENTS) requirements-test.txt \
	$(wildcard msg_defs/package.xml msg_defs/CMakeLists.txt msg_defs/msg/*.msg msg_defs/srv/*.srv) \
	tools/fix_ros_cmake_exports.py tools/build_msgs.sh tools/install_ament_layout.py \
	ppf_tma/dependencies.py \
	setup.py $(wildcard setup.cfg) package.xml

.PHONY: setup msgs test test-ros test-other-distros lint bench demo clean distclean FORCE

setup: $(STAMP) $(LAYOUT_STAMP)

$(VENV): $(STAMP)

# A venv of another distribution (or none recorded) is out of date whatever the file times.
ifneq ($(VENV_DISTRO),$(ROS_DISTRO))
$(STAMP): FORCE
endif

$(STAMP): $(SETUP_INPUTS)
	@if [ -f $(VENV)/pyvenv.cfg ] && [ "$$(cat $(DISTRO_RECORD) 2>/dev/null)" != $(ROS_DISTRO) ]; \
	then echo "make setup: $(VENV) has ROS 2 '$$(cat $(DISTRO_RECORD) 2>/dev/null || \
	  echo unrecorded)', not $(ROS_DISTRO): removing it to build it anew"; rm -rf $(VENV); fi
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q $$(grep -E '^(pip|setuptools)==' requirements.txt)
	$(PIP) install -q -r requirements.txt -r $(ROS_REQUIREMENTS) -r requirements-test.txt
	$(PIP) check
	$(PY) tools/fix_ros_cmake_exports.py
	VIRTUAL_ENV=$(abspath $(VENV)) tools/build_msgs.sh
	$(PY) -c "from ppf_tma_msgs.msg import Bearing, TrackEstimate"
	$(PIP) install -q --no-deps --no-build-isolation -e .
	$(PY) tools/install_ament_layout.py
	echo $(ROS_DISTRO) > $(DISTRO_RECORD)
	touch $@

# A launch file added (or renamed) gets its link in share/ppf_tma/launch (edits are live).
$(LAYOUT_STAMP): $(STAMP) $(wildcard launch/*.launch.xml)
	$(PY) tools/install_ament_layout.py
	touch $@

# Rebuild only the interfaces (after editing msg_defs/).
msgs:
	VIRTUAL_ENV=$(abspath $(VENV)) tools/build_msgs.sh

# The test modules run on TEST_WORKERS processes (pytest-xdist), a module per process at a
# time (each ROS module has its own domain id; test/conftest.py puts the longest first).  Most
# of a ROS test's time is spent waiting for nodes, so three processes on two cores take half
# the wall time of one (docs/benchmarks.md); `make test TEST_WORKERS=0` runs them in this one.
TEST_WORKERS ?= 3

test: lint
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile test

# What depends on the distribution: ruff and mypy (against its rclpy), the tests that start
# nodes (-m ros: DDS, launch files, bags played and recorded over DDS, the colcon build) and
# those that use its message classes or its pins without starting nodes (-m distro).
# Here every module starts nodes: two at a time, so that three scenarios at 200-400x time scale
# do not starve each other's best-effort readers on two cores (a CI run with three lost 12 %
# of a tracker's bearings).
TEST_ROS_WORKERS ?= 2

test-ros: lint
	$(PY) -m pytest -q -n $(TEST_ROS_WORKERS) --dist loadfile -m "ros or distro" test

# CI's second half: test-ros on every distribution but the default, each in a venv of its own
# (.venv-kilted), beside the default's .venv.
OTHER_ROS_DISTROS := $(filter-out $(DEFAULT_ROS_DISTRO),$(ROS_DISTROS))
test-other-distros:
	set -e; for d in $(OTHER_ROS_DISTROS); do \
	  $(MAKE) --no-print-directory test-ros ROS_DISTRO=$$d VENV=.venv-$$d; done

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy ppf_tma benchmarks

# The developer's benchmarks (benchmarks/: pytest-benchmark; numbers, not pass or fail; never
# part of `make test`).  BENCH_ARGS selects and sizes them (benchmarks/conftest.py's options):
# `make bench BENCH_ARGS='-m ros'` runs the measurements of a real tracker node instead.
BENCH_ARGS ?= -m "not ros"

bench: setup
	$(PY) -m pytest benchmarks $(BENCH_ARGS)

demo: setup
	$(VENV)/bin/ppf-tma demo

clean:
	rm -rf build log install

distclean: clean
	rm -rf $(VENV) $(foreach d,$(ROS_DISTROS),.venv-$(d))
