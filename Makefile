# Two commands for a newcomer: `make run` (set up + default scenario) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run test lint bench clean

# System libraries first (scripts/system-deps.sh: installed when root, else the apt-get line
# and exit 2), so that nothing fails later on a missing shared object.
setup:
	@bash scripts/system-deps.sh
	@$(MAKE) --no-print-directory $(STAMP)

# torch==2.13.0 first: on these machines it is a CPU wheel on local disk, and installing it before
# the package keeps pip from resolving a multi-GB CUDA build (the package asks for torch>=2.13).
# The dev and ray extras: the test suite runs the sweep engine on a real local Ray.
$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt torch==2.13.0
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,ray]'
	touch $(STAMP)

run: setup
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/husky-sim run

test: setup
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q

lint: setup
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

# The bench extra (mujoco-lidar) first, so that lidar_vs_mujoco_lidar_ratio is never null.
bench: setup
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[bench]'
	$(BIN)/husky-sim bench

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
