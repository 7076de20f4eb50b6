# Two commands: `make demo` (the main job) and `make test` (all tests). Both set up first.
SHELL := /bin/bash
ENV := source scripts/env.sh &&
PYTEST_ARGS ?=

TRIALS_ARGS ?=

.PHONY: setup demo test trials bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	@$(ENV) python -m contact_aware_bringup.demo $(DEMO_ARGS)

test: setup
	@$(ENV) export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST && python -m pytest -p no:cacheprovider $(PYTEST_ARGS)

trials: setup
	@$(ENV) python -m contact_aware_bringup.trials $(TRIALS_ARGS)

bench: setup
	@$(ENV) python -m contact_aware_bringup.bench_simulator $(BENCH_ARGS) && python -m contact_aware_bringup.bench_controller && python -m contact_aware_bringup.bench_localizer && python -m contact_aware_planning.benchmark

clean:
	rm -rf build .venv
