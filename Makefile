# safeqp: two commands do all the set-up on a fresh machine.
#   make test    create .venv, install safeqp with its test extra, run the tests
#   make paper   create .venv if needed, install, run the paper's whole study
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: test paper bench install clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest

paper: $(STAMP)
	$(BIN)/safeqp find-scenarios configs/paper.yaml --out results/scenarios.h5 --overwrite
	$(BIN)/safeqp run --scenarios results/scenarios.h5 --out results/run.h5 --overwrite
	$(BIN)/safeqp analyze results/run.h5 --out results/analysis --overwrite

bench: $(STAMP)
	$(BIN)/safeqp bench

clean:
	rm -rf $(VENV) results/*.h5 results/analysis
