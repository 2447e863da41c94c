# The two set-up commands of the README: `make demo` (main job) and `make test` (whole suite).
# Each creates the virtual environment .venv from requirements.txt first (ROS 2 Jazzy wheels
# included), then installs this package into it in editable mode.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/demo

.PHONY: demo test bench lint clean

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps -e .
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m exo_rmrctc.demo --out $(OUT)

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)  # not a set-up command: runs every benchmark once the venv exists
	for b in bench/bench_*.py; do $(BIN)/python $$b || exit 1; done

lint: $(STAMP)
	$(BIN)/ruff check exo_rmrctc test bench

clean:
	rm -rf $(VENV) out build install log
