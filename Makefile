# safeqp: two commands do all the set-up on a fresh machine.
#   make test    create .venv, install safeqp with its test extra, run the tests
#   make paper   create .venv if needed, install, run the paper's whole study
#   make ablation  the constraint variants on three scenario sets -> results/ablation/, docs/ablation.md
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: test paper ablation bench install clean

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

# The ablation (docs/ablation.md): each constraint variant alone, the combination that holds the
# limits (configs/safest.yaml) and the speed barrier, on the paper's 50 scenarios, a fresh set of 200
# and a two-obstacle set; one compare table per set.
ABL      := results/ablation
VARIANTS := per_link predict guard precontact force_predicted normal_guard torque_box acceleration dt1 dt05
RUN      := $(BIN)/safeqp run --overwrite --with-constraints
LABELS   := --label "no constraints" --label paper $(foreach v,$(VARIANTS),--label $(v)) --label safest --label speed_barrier

ablation: $(STAMP)
	@set -e; start=$$(date +%s); mkdir -p $(ABL)/paper $(ABL)/fresh $(ABL)/two_obstacles docs/figures; \
	$(BIN)/safeqp find-scenarios configs/paper.yaml --out $(ABL)/paper/scenarios.h5 --overwrite; \
	$(BIN)/safeqp find-scenarios configs/ablation/fresh.yaml --out $(ABL)/fresh/scenarios.h5 --overwrite; \
	$(BIN)/safeqp find-scenarios configs/ablation/two_obstacles.yaml --out $(ABL)/two_obstacles/scenarios.h5 --overwrite; \
	for set in paper fresh; do \
	  dir=$(ABL)/$$set; \
	  $(BIN)/safeqp run --overwrite -s $$dir/scenarios.h5 -c configs/paper.yaml -o $$dir/paper.h5; \
	  for v in $(VARIANTS) speed_barrier; do $(RUN) -s $$dir/scenarios.h5 -c configs/ablation/$$v.yaml -o $$dir/$$v.h5; done; \
	  $(RUN) -s $$dir/scenarios.h5 -c configs/safest.yaml -o $$dir/safest.h5; \
	  $(BIN)/safeqp compare $$dir/paper.h5 $(foreach v,$(VARIANTS),$$dir/$(v).h5) $$dir/safest.h5 $$dir/speed_barrier.h5 \
	    --arm both $(LABELS) --out $$dir/compare --overwrite; \
	  cp $$dir/compare/compare.png docs/figures/ablation-$$set.png; \
	done; \
	dir=$(ABL)/two_obstacles; \
	$(BIN)/safeqp run --overwrite -s $$dir/scenarios.h5 -c configs/ablation/two_obstacles.yaml -o $$dir/paper.h5; \
	$(RUN) -s $$dir/scenarios.h5 -c configs/safest.yaml -o $$dir/safest.h5; \
	$(BIN)/safeqp compare $$dir/paper.h5 $$dir/safest.h5 --arm both --label "no constraints" --label paper \
	  --label safest --out $$dir/compare --overwrite; \
	cp $$dir/compare/compare.png docs/figures/ablation-two_obstacles.png; \
	awk '/^<!-- include .* -->$$/ { f = $$3; while ((getline line < f) > 0) print line; close(f); next } { print }' \
	  docs/ablation.in.md > docs/ablation.md; \
	echo "make ablation: $$(( $$(date +%s) - start )) s -> $(ABL)/*/compare/, docs/ablation.md"

bench: $(STAMP)
	$(BIN)/safeqp bench

clean:
	rm -rf $(VENV) results/*.h5 results/analysis
