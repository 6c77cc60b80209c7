# apf_explorer: every target does its own set-up, idempotently.
#   make demo   set up, then run the demo (headless)
#   make test   set up, then run every test (pytest on cores, integration on the sim)
#   make bench  set up, then run the benchmarks (make montecarlo: the 20-world campaign)
#   make setup  only the set-up: apt packages, .venv, catkin workspace
# Manual use afterwards:  source env.sh  (then roslaunch apf_explorer ...)

SHELL := /bin/bash
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
VENV := $(ROOT)/.venv
# The catkin workspace lives outside the package tree (rosrun searches the package
# folder recursively and would find the workspace's copies of every node), in the
# user's cache, one per clone; env.sh computes the same path.
WS := $(shell bash -c 'source $(ROOT)/env.sh --print-ws')
STAMPS := $(ROOT)/.stamps
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

APT_PACKAGES := ros-core python3-rospy python3-tf2-ros python3-sensor-msgs python3-nav-msgs \
  python3-visualization-msgs python3-rostest librostest-dev catkin ros-robot-state-publisher python3-std-srvs \
  python3-std-msgs python3-geometry-msgs python3-rosgraph-msgs python3-rosbag python3-roslaunch \
  python3-venv python3-setuptools rosbash rviz xvfb x11-apps imagemagick \
  ros-message-generation ros-message-runtime python3-genpy ros-std-msgs ros-geometry-msgs

PKG_SOURCES := CMakeLists.txt package.xml setup.py $(wildcard nodes/*) $(wildcard msg/*.msg srv/*.srv)

.PHONY: all setup demo test test-unit test-integration bench montecarlo clean

all: setup

setup: $(STAMPS)/apt $(STAMPS)/venv $(STAMPS)/ws

$(STAMPS)/apt: Makefile
	@mkdir -p $(STAMPS)
	@missing=$$(for p in $(APT_PACKAGES); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "apt: installing $$missing"; \
	  $(SUDO) apt-get update -q && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -q --no-install-recommends $$missing; \
	fi
	@touch $@

# pip runs with PYTHONPATH empty: a shell that sourced another clone's env.sh has that
# clone's venv on PYTHONPATH, and pip would find the packages there and install none.
$(STAMPS)/venv: requirements.txt $(STAMPS)/apt
	@[ -x $(VENV)/bin/python ] || /usr/bin/python3 -m venv --system-site-packages $(VENV)
	PYTHONPATH= $(VENV)/bin/pip install -q --disable-pip-version-check -r requirements.txt 2>&1 | { grep -v "is ignored: it is neither" || true; }; test $${PIPESTATUS[0]} -eq 0
	@touch $@

$(STAMPS)/ws: $(PKG_SOURCES) $(STAMPS)/apt
	@mkdir -p $(WS)/src
	@ln -sfn $(ROOT) $(WS)/src/apf_explorer
	@rm -rf $(ROOT)/.ws
	cd $(WS) && catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON > $(WS)/catkin_make.log 2>&1 \
	  || { tail -30 $(WS)/catkin_make.log; exit 1; }
	@touch $@

demo: setup
	@source $(ROOT)/env.sh && python3 -m apf_explorer.demo $(DEMO_ARGS)

test: test-unit test-integration

test-unit: setup
	@source $(ROOT)/env.sh && python3 -m pytest -q test/unit

# One pass: a test that fails fails the suite (a rerun would hide a race). Two workers
# (pytest-xdist), each with its own ROS master, a file at a time, the longest files first
# (test/integration/conftest.py); the tests marked `serial` (they measure the whole
# machine) run afterwards, alone.
test-integration: setup
	@source $(ROOT)/env.sh && python3 -m pytest -q -n 2 --dist loadfile -m "not serial" \
	  --durations=12 test/integration && python3 -m pytest -q -m serial test/integration

# Every benchmark, each printing its table and writing bench/results/<name>.json; a missed
# goal does not stop the others, the target fails at the end. The Monte-Carlo run here is
# short (3 worlds + 1 trap); `make montecarlo` runs the README's 20 worlds + 2 traps.
BENCHES := mission rtf census rates aruco_range camera_cost map_accuracy "montecarlo 3 --trap 1"

bench: setup
	@source $(ROOT)/env.sh && failed=""; \
	for b in $(BENCHES); do echo "== bench/$$b"; bench/$$b || failed="$$failed $$b"; done; \
	if [ -n "$$failed" ]; then echo "bench: goals missed or errors in:$$failed"; exit 1; fi

# A campaign (campaigns/montecarlo.yaml) on the campaign runner; an interrupted run resumes
# (runs/montecarlo holds it: delete it to start again).
MONTECARLO_OUT ?= $(ROOT)/runs/montecarlo

montecarlo: setup
	@source $(ROOT)/env.sh && bench/montecarlo 20 --trap 2 --out $(MONTECARLO_OUT)

clean:
	rm -rf $(WS) $(STAMPS)
