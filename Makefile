# fourpin: `make demo` (the main job) and `make test` (all tests) set up what they need.
SHELL := /bin/bash
ENV := set +u; . ./env.sh; set -u;
# A per-run ROS domain keeps concurrent runs apart; discovery stays on loopback (env.sh).
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))

.PHONY: setup demo test test-core test-ros lint bench clean

setup:
	@bash tools/bootstrap.sh

demo: setup
	@$(ENV) fourpin-demo

test: setup lint test-core test-ros

lint:
	@$(ENV) ruff check src tests bench tools fourpin_sim fourpin_gqs fourpin_policy

test-core:
	@$(ENV) python -m pytest -q tests

test-ros:
	@$(ENV) colcon test --return-code-on-test-failure --event-handlers console_direct- \
	  --pytest-args -q && colcon test-result --verbose

bench: setup
	@$(ENV) python -m bench

clean:
	rm -rf build install log .venv
