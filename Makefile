# safeqp: two commands do all the set-up on a fresh machine.
#   make test    create .venv, install safeqp with its test extra, run the tests
#   make paper   create .venv if needed, install, run the paper's whole study
#   make ablation  the constraint variants on three scenario sets -> results/ablation/, docs/ablation.md
#   make heldout   the combination chosen to hold the limits, checked on seven held-out sets -> docs/heldout.md
#   make horizon   the paper's constraints and the combination judged at 5 to 8 s -> docs/horizon.md
#                (make ablation-report, heldout-report, horizon-report, robots-report, human-report: pages again
#                from the run files)
#   make reproduction  the paper's tables beside safeqp's, four columns -> results/reproduction/, docs/reproduction.md
#   make robots  the paper's study on a UR5 and a Franka Panda -> results/robots/, docs/robots.md
#   make human   ISO/TS 15066 body regions, a human of body parts, walking humans -> results/human/, docs/human.md
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: test paper ablation ablation-report heldout heldout-report horizon horizon-report reproduction robots robots-report human human-report bench install clean

# A long target ends by writing its page with its -report target. Called through this variable, not
# $(MAKE) in the recipe itself, so that `make -n TARGET` only prints the commands (make runs a recipe
# line that names $(MAKE) even with -n).
REPORT   = $(MAKE) --no-print-directory
# Writes a page from its .in.md: each line <!-- include FILE --> is replaced by FILE's content.
INCLUDE := awk '/^<!-- include .* -->$$/ { f = $$3; while ((getline line < f) > 0) print line; close(f); next } { print }'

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

# The ablation (docs/ablation.md): each constraint variant alone, the combination chosen to hold the
# limits (configs/safest.yaml), that combination without its joint-velocity limit and the speed barrier,
# on the paper's 50 scenarios and a fresh set of 200; the combinations on a two-obstacle set; one compare
# table per set. make heldout checks the combination on seven held-out sets (docs/heldout.md).
ABL      := results/ablation
VARIANTS := per_link predict guard precontact force_predicted normal_guard torque_box acceleration dt1 dt05 joint_velocity \
            inertia
RUN      := $(BIN)/safeqp run --overwrite --with-constraints
LABELS   := --label "no constraints" --label paper $(foreach v,$(VARIANTS),--label $(v)) --label safest \
            --label safest_uncapped --label speed_barrier
COMBINED := --label "no constraints" --label paper --label safest --label safest_uncapped

# Both arms of the paper's setup and the combinations on scenario set $(1) with its own config; $(2): also
# the combination without its velocity limit.
define combinations
	  dir=$(ABL)/$(1); \
	  $(BIN)/safeqp find-scenarios configs/ablation/$(1).yaml --out $$dir/scenarios.h5 --overwrite; \
	  $(BIN)/safeqp run --overwrite -s $$dir/scenarios.h5 -c configs/ablation/$(1).yaml -o $$dir/paper.h5; \
	  $(RUN) -s $$dir/scenarios.h5 -c configs/safest.yaml -o $$dir/safest.h5; \
	  $(if $(2),$(RUN) -s $$dir/scenarios.h5 -c configs/ablation/safest_uncapped.yaml -o $$dir/safest_uncapped.h5;)
endef

# The comparison of the runs $(2) on scenario set $(1), labelled $(3), and its figure in docs/figures/.
define compare
	  $(BIN)/safeqp compare $(foreach r,$(2),$(ABL)/$(1)/$(r).h5) --arm both $(3) --baseline paper \
	    --out $(ABL)/$(1)/compare --overwrite > /dev/null; \
	  cp $(ABL)/$(1)/compare/compare.png docs/figures/ablation-$(1).png;
endef

ablation: $(STAMP)
	@set -e; start=$$(date +%s); mkdir -p $(ABL)/paper $(ABL)/fresh $(ABL)/two_obstacles; \
	$(BIN)/safeqp find-scenarios configs/paper.yaml --out $(ABL)/paper/scenarios.h5 --overwrite; \
	$(BIN)/safeqp find-scenarios configs/ablation/fresh.yaml --out $(ABL)/fresh/scenarios.h5 --overwrite; \
	for set in paper fresh; do \
	  dir=$(ABL)/$$set; \
	  $(BIN)/safeqp run --overwrite -s $$dir/scenarios.h5 -c configs/paper.yaml -o $$dir/paper.h5; \
	  for v in $(VARIANTS) safest_uncapped speed_barrier; do $(RUN) -s $$dir/scenarios.h5 -c configs/ablation/$$v.yaml -o $$dir/$$v.h5; done; \
	  $(RUN) -s $$dir/scenarios.h5 -c configs/safest.yaml -o $$dir/safest.h5; \
	done; \
	$(call combinations,two_obstacles,uncapped) \
	$(REPORT) ablation-report; \
	echo "make ablation: $$(( $$(date +%s) - start )) s -> $(ABL)/{paper,fresh,two_obstacles}/compare/, docs/ablation.md"

# The compare tables, figures and page of make ablation from its run files (about a minute; no simulation).
ablation-report: $(STAMP)
	@set -e; mkdir -p docs/figures; \
	$(call compare,paper,paper $(VARIANTS) safest safest_uncapped speed_barrier,$(LABELS)) \
	$(call compare,fresh,paper $(VARIANTS) safest safest_uncapped speed_barrier,$(LABELS)) \
	$(call compare,two_obstacles,paper safest safest_uncapped,$(COMBINED)) \
	$(INCLUDE) docs/ablation.in.md > docs/ablation.md; \
	echo "make ablation-report: $(ABL)/{paper,fresh,two_obstacles}/compare/, docs/ablation.md"

# The combination on seven sets held out from the choice of its options (docs/heldout.md): the paper's
# setup and safest on each, and safest without its velocity limit on the first two and the seventh; on the
# second and the seventh, safest with each other option taken back in turn; on the first five and make
# ablation's, safest with its velocity limit at 8 rad/s, the combination as it was chosen (the torque norm
# and the force normal guard, which the fifth set breaks and the sixth was drawn after) and the speed
# barrier (make ablation runs it on its first two sets); on every set safest with the normal guard, which
# it had until the sixth set, the combination as chosen on the sixth and seventh too, and safest without
# its early force rows, also on an eighth set drawn after it. Its page pools the first four sets with make
# ablation's, so that runs first.
WITHOUT := energy_margin per_link predict axis_limit force_margin precontact force_pose torque_box \
           prediction_passes
# The sets that run them: the second held-out set, where safest reaches as many goals as the paper's
# constraints, and the seventh, where it falls furthest behind.
WITHOUT_SETS := heldout2 heldout7
# Stops with a message naming the first of the files $(1) that is missing, the target $(2) that makes it
# and, if given, why it is needed ($(3)).
needs = for f in $(1); do test -f $$f || { echo "$$f is missing: run make $(2) first$(if $(3), ($(3)))" >&2; \
        exit 2; }; done
ABLATION_COMPARES := $(foreach s,paper fresh two_obstacles,$(ABL)/$(s)/compare/compare.json)
NEEDS_ABLATION     = $(call needs,$(ABLATION_COMPARES),ablation,docs/heldout.md pools its sets with the held-out ones)

heldout: $(STAMP)
	@set -e; $(NEEDS_ABLATION); start=$$(date +%s); \
	mkdir -p $(foreach s,$(HELDOUT) heldout5 $(LATER) heldout8,$(ABL)/$(s)); \
	$(call combinations,heldout,uncapped) \
	$(call combinations,heldout2,uncapped) \
	$(call combinations,heldout3,) \
	$(call combinations,heldout4,) \
	$(call combinations,heldout5,) \
	$(call combinations,heldout6,) \
	$(call combinations,heldout7,uncapped) \
	$(call combinations,heldout8,) \
	for s in $(WITHOUT_SETS); do for v in $(WITHOUT); do \
	  $(RUN) -s $(ABL)/$$s/scenarios.h5 -c configs/ablation/safest_without/$$v.yaml -o $(ABL)/$$s/without_$$v.h5; \
	done; done; \
	for s in $(EVERY_SET); do \
	  $(RUN) -s $(ABL)/$$s/scenarios.h5 -c configs/ablation/safest_cap8.yaml -o $(ABL)/$$s/safest_cap8.h5; \
	done; \
	for s in $(filter-out paper fresh,$(EVERY_SET)); do \
	  $(RUN) -s $(ABL)/$$s/scenarios.h5 -c configs/ablation/speed_barrier.yaml -o $(ABL)/$$s/speed_barrier.h5; \
	done; \
	for s in $(filter-out $(WITHOUT_SETS),$(CANDIDATE_SETS)); do \
	  $(RUN) -s $(ABL)/$$s/scenarios.h5 -c configs/ablation/safest_without/precontact.yaml \
	    -o $(ABL)/$$s/without_precontact.h5; \
	done; \
	for s in $(ALL_SETS); do \
	  $(RUN) -s $(ABL)/$$s/scenarios.h5 -c configs/ablation/safest_torque.yaml -o $(ABL)/$$s/safest_torque.h5; \
	  $(RUN) -s $(ABL)/$$s/scenarios.h5 -c configs/ablation/safest_normal_guard.yaml \
	    -o $(ABL)/$$s/safest_normal_guard.h5; \
	done; \
	$(REPORT) heldout-report; \
	echo "make heldout: $$(( $$(date +%s) - start )) s -> $(ABL)/heldout*/compare/, docs/heldout.md"

# The compare tables, figures and page of make heldout from its run files (no simulation), with the goals
# pooled over the first four held-out sets, over these and make ablation's, and over all ten sets; safest
# with its velocity limit at 8 rad/s, with the normal guard and as chosen beside safest on every set, pooled.
HELDOUT   := heldout heldout2 heldout3 heldout4
# The sets drawn after options were tried on the sets before them: the sixth (the inertia metric), the
# seventh (safest without the normal guard).
LATER     := heldout6 heldout7
# A variable, since a label's comma would split the arguments of $(call compare,...).
LATER_LABELS := --label "no constraints" --label paper --label safest --label "safest with the normal guard" \
                --label "as chosen (torque norm)"
EVERY_SET := paper fresh two_obstacles $(HELDOUT) heldout5
ALL_SETS  := $(EVERY_SET) $(LATER)
# safest without its early force rows on all ten sets (the second and seventh run it with the others taken
# back) and on an eighth held-out set, drawn after it had been tried on the ten: a candidate that the pages
# set beside safest.
CANDIDATE_SETS := $(ALL_SETS) heldout8
PRECONTACT_LABELS := --label paper --label safest --label "safest without precontact"
heldout-report: $(STAMP)
	@set -e; $(NEEDS_ABLATION); \
	$(call needs,$(foreach r,paper safest safest_uncapped,$(ABL)/heldout/$(r).h5 $(ABL)/heldout2/$(r).h5) \
	  $(foreach s,$(WITHOUT_SETS),$(ABL)/$(s)/safest_uncapped.h5 $(foreach v,$(WITHOUT),$(ABL)/$(s)/without_$(v).h5)) \
	  $(foreach s,heldout3 heldout4 heldout5 $(LATER) heldout8,$(ABL)/$(s)/paper.h5 $(ABL)/$(s)/safest.h5) \
	  $(foreach s,$(EVERY_SET),$(foreach r,safest_cap8 speed_barrier,$(ABL)/$(s)/$(r).h5)) \
	  $(foreach s,$(ALL_SETS),$(foreach r,safest_torque safest_normal_guard,$(ABL)/$(s)/$(r).h5)) \
	  $(foreach s,$(CANDIDATE_SETS),$(ABL)/$(s)/without_precontact.h5),heldout); \
	mkdir -p docs/figures; \
	$(call compare,heldout,paper safest safest_uncapped,$(COMBINED)) \
	$(call compare,heldout2,paper safest safest_uncapped,$(COMBINED)) \
	$(call compare,heldout3,paper safest,--label "no constraints" --label paper --label safest) \
	$(call compare,heldout4,paper safest,--label "no constraints" --label paper --label safest) \
	$(call compare,heldout5,paper safest safest_cap8,--label "no constraints" --label paper --label safest \
	  --label "safest at 8 rad/s") \
	$(call compare,heldout6,paper safest safest_normal_guard safest_torque,$(LATER_LABELS)) \
	$(call compare,heldout7,paper safest safest_normal_guard safest_torque,$(LATER_LABELS)) \
	for s in $(WITHOUT_SETS); do \
	  $(BIN)/safeqp compare $(ABL)/$$s/safest.h5 $(ABL)/$$s/safest_uncapped.h5 \
	    $(foreach v,$(WITHOUT),$(ABL)/$$s/without_$(v).h5) $(ABL)/$$s/safest_normal_guard.h5 \
	    $(ABL)/$$s/safest_torque.h5 --label safest --label "without joint_velocity" \
	    $(foreach v,$(WITHOUT),--label "without $(v)") --label "with normal_guard" \
	    --label "as chosen (torque norm, normal_guard)" --out $(ABL)/$$s/without --overwrite > /dev/null; \
	  cp $(ABL)/$$s/without/compare.png docs/figures/$$s-without.png; \
	done; \
	$(BIN)/safeqp show $(ABL)/heldout4/safest_normal_guard.h5 --scenario 196 --video none --out $(ABL)/heldout4/show \
	  --overwrite > /dev/null; \
	cp $(ABL)/heldout4/show/scenario-196-dashboard.png docs/figures/heldout4-scenario-196-guard.png; \
	$(BIN)/safeqp feasibility $(ABL)/heldout4/safest_normal_guard.h5 --scenario 196 --steps 1796-1830 \
	  --figure docs/figures/heldout4-scenario-196-guard-feasibility.png --overwrite > /dev/null; \
	$(BIN)/safeqp feasibility $(ABL)/heldout4/safest_torque.h5 --scenario 196 --steps 1196-1222 \
	  --figure docs/figures/heldout4-scenario-196-torque-feasibility.png --overwrite > /dev/null; \
	$(BIN)/safeqp feasibility $(ABL)/heldout5/safest.h5 --scenario 185 --steps 785-808 \
	  --figure docs/figures/heldout5-scenario-185-feasibility.png --overwrite > /dev/null; \
	$(BIN)/safeqp feasibility $(ABL)/heldout5/safest_torque.h5 --scenario 185 --steps 785-808 \
	  --figure docs/figures/heldout5-scenario-185-torque-feasibility.png --overwrite > /dev/null; \
	$(BIN)/safeqp pool $(foreach s,$(HELDOUT),$(ABL)/$(s)/compare/compare.json) --out $(ABL)/pool_heldout \
	  --overwrite > /dev/null; \
	$(BIN)/safeqp pool $(ABLATION_COMPARES) $(foreach s,$(HELDOUT),$(ABL)/$(s)/compare/compare.json) \
	  --out $(ABL)/pool_all --overwrite > /dev/null; \
	$(BIN)/safeqp pool $(ABLATION_COMPARES) $(foreach s,$(HELDOUT) heldout5 $(LATER),$(ABL)/$(s)/compare/compare.json) \
	  --out $(ABL)/pool_ten --overwrite > /dev/null; \
	for s in $(EVERY_SET); do \
	  $(BIN)/safeqp compare \
	    $(foreach r,paper safest safest_cap8 safest_normal_guard safest_torque speed_barrier,$(ABL)/$$s/$(r).h5) \
	    --arm with --label paper --label safest --label "safest at 8 rad/s" --label "safest with the normal guard" \
	    --label "as chosen (torque norm)" --label "speed barrier" --baseline paper \
	    --out $(ABL)/every_set/$$s --overwrite > /dev/null; \
	done; \
	$(BIN)/safeqp pool $(foreach s,$(EVERY_SET),$(ABL)/every_set/$(s)/compare.json) --out $(ABL)/pool_every_set \
	  --overwrite > /dev/null; \
	for s in $(CANDIDATE_SETS); do \
	  $(BIN)/safeqp compare $(foreach r,paper safest without_precontact,$(ABL)/$$s/$(r).h5) --arm with \
	    $(PRECONTACT_LABELS) --baseline paper --out $(ABL)/precontact/$$s --overwrite > /dev/null; \
	done; \
	$(BIN)/safeqp pool $(foreach s,$(ALL_SETS),$(ABL)/precontact/$(s)/compare.json) --out $(ABL)/pool_precontact \
	  --overwrite > /dev/null; \
	$(INCLUDE) docs/heldout.in.md > docs/heldout.md; \
	echo "make heldout-report: $(ABL)/heldout*/compare/, docs/heldout.md"

# Goals against the horizon (docs/horizon.md): the paper's constraints and safest simulated for 8 s instead
# of 5 s on the three sets of make ablation and the first three of make heldout, and judged at 5 to 8 s
# (safeqp compare --until): when the goals arrive that the 5-s success test misses. Needs those targets'
# scenario files.
HORIZON_SETS := paper fresh two_obstacles heldout heldout2 heldout3
HORIZONS     := 5 6 7 8
HOR          := $(ABL)/horizon
NEEDS_SETS    = $(call needs,$(foreach s,$(HORIZON_SETS),$(ABL)/$(s)/scenarios.h5),ablation and make heldout,make \
                horizon reruns their scenario sets)

horizon: $(STAMP)
	@set -e; $(NEEDS_SETS); start=$$(date +%s); \
	for s in $(HORIZON_SETS); do for r in paper safest; do \
	  $(RUN) -s $(ABL)/$$s/scenarios.h5 -c configs/ablation/horizon/$$r.yaml -o $(ABL)/$$s/horizon_$$r.h5; \
	done; done; \
	$(REPORT) horizon-report; \
	echo "make horizon: $$(( $$(date +%s) - start )) s -> $(HOR)/, docs/horizon.md"

# The comparisons at each horizon, pooled over the six sets, the goals against the horizon (safeqp horizon)
# and docs/horizon.md (no simulation).
horizon-report: $(STAMP)
	@set -e; $(call needs,$(foreach s,$(HORIZON_SETS),$(ABL)/$(s)/horizon_paper.h5 $(ABL)/$(s)/horizon_safest.h5),horizon); \
	mkdir -p docs/figures; \
	for t in $(HORIZONS); do \
	  for s in $(HORIZON_SETS); do \
	    $(BIN)/safeqp compare $(ABL)/$$s/horizon_paper.h5 $(ABL)/$$s/horizon_safest.h5 --until $$t --label paper \
	      --label safest --out $(HOR)/until_$$t/$$s/compare --overwrite > /dev/null; \
	  done; \
	  $(BIN)/safeqp pool $(foreach s,$(HORIZON_SETS),$(HOR)/until_$$t/$(s)/compare/compare.json) \
	    --out $(HOR)/until_$$t/pool --overwrite > /dev/null; \
	done; \
	$(BIN)/safeqp horizon $(foreach s,$(HORIZON_SETS),$(ABL)/$(s)/horizon_paper.h5 $(ABL)/$(s)/horizon_safest.h5 \
	  --label paper --label safest) --out $(HOR)/goals --overwrite > /dev/null; \
	cp $(HOR)/goals/horizon.png docs/figures/horizon.png; \
	$(INCLUDE) docs/horizon.in.md > docs/horizon.md; \
	echo "make horizon-report: $(HOR)/, docs/horizon.md"

# The reproduction (docs/reproduction.md): the paper's study with the correct spring torque (point),
# with the paper code's (its own scenario search), on a second scenario draw, and the first set with a
# 1 ms step; plus the paper's dropped scenario 50 built by hand.
REP := results/reproduction

reproduction: $(STAMP)
	@set -e; start=$$(date +%s); mkdir -p $(REP) docs/figures; \
	for col in point:configs/paper.yaml paper_code:configs/reproduction/paper_code.yaml \
	           second_draw:configs/reproduction/second_draw.yaml scenario50:configs/reproduction/scenario50.yaml; do \
	  name=$${col%%:*}; config=$${col#*:}; mkdir -p $(REP)/$$name; \
	  $(BIN)/safeqp find-scenarios $$config --out $(REP)/$$name/scenarios.h5 --overwrite; \
	  $(BIN)/safeqp run --overwrite -s $(REP)/$$name/scenarios.h5 -o $(REP)/$$name/run.h5; \
	done; \
	mkdir -p $(REP)/dt1; \
	$(BIN)/safeqp run --overwrite -s $(REP)/point/scenarios.h5 -c configs/reproduction/dt1.yaml -o $(REP)/dt1/run.h5; \
	$(BIN)/safeqp reproduction $(REP)/point/run.h5 $(REP)/paper_code/run.h5 $(REP)/second_draw/run.h5 $(REP)/dt1/run.h5 \
	  --label point --label paper_code --label "second draw" --label "point, dt 1 ms" \
	  --scenario50 $(REP)/scenario50/run.h5 --out $(REP)/report --overwrite; \
	cp $(REP)/report/reproduction.png docs/figures/reproduction.png; \
	$(INCLUDE) docs/reproduction.in.md > docs/reproduction.md; \
	echo "make reproduction: $$(( $$(date +%s) - start )) s -> $(REP)/report/, docs/reproduction.md"

# The study on real arms (docs/robots.md): the paper's 50 scenarios drawn for each robot (the paper's
# arm, configs/ur5.yaml, configs/panda.yaml), both arms, the constraints of configs/safest.yaml and
# the combination as it was chosen (configs/ablation/safest_torque.yaml: the torque norm and the force
# normal guard); then the step costs of each
# (safeqp bench, one session).
ROB := results/robots

robots: $(STAMP)
	@set -e; start=$$(date +%s); \
	for arm in paper ur5 panda; do \
	  dir=$(ROB)/$$arm; mkdir -p $$dir; \
	  if [ $$arm = paper ]; then config=configs/paper.yaml; safest=configs/safest.yaml; \
	    torque=configs/ablation/safest_torque.yaml; \
	  else config=configs/$$arm.yaml; safest=configs/robots/$${arm}_safest.yaml; \
	    torque=configs/robots/$${arm}_safest_torque.yaml; fi; \
	  $(BIN)/safeqp find-scenarios $$config --out $$dir/scenarios.h5 --overwrite; \
	  $(BIN)/safeqp run --overwrite -s $$dir/scenarios.h5 -c $$config -o $$dir/run.h5; \
	  $(RUN) -s $$dir/scenarios.h5 -c $$safest -o $$dir/safest.h5; \
	  $(RUN) -s $$dir/scenarios.h5 -c $$torque -o $$dir/safest_torque.h5; \
	done; \
	for arm in paper ur5 panda; do \
	  echo "### $$arm (\`safeqp bench --config configs/$$arm.yaml --no-study\`)"; echo; \
	  $(BIN)/safeqp bench --config configs/$$arm.yaml --no-study --markdown; echo; \
	done > $(ROB)/bench.md; \
	$(REPORT) robots-report; \
	echo "make robots: $$(( $$(date +%s) - start )) s -> $(ROB)/*/compare/, docs/robots.md"

# The compare tables, figures and page of make robots from its run files and bench.md (seconds; no simulation).
robots-report: $(STAMP)
	@set -e; $(call needs,$(foreach a,paper ur5 panda,$(ROB)/$(a)/run.h5 $(ROB)/$(a)/safest.h5 $(ROB)/$(a)/safest_torque.h5) \
	  $(ROB)/bench.md,robots); \
	mkdir -p docs/figures; \
	for arm in paper ur5 panda; do \
	  dir=$(ROB)/$$arm; \
	  $(BIN)/safeqp compare $$dir/run.h5 $$dir/safest.h5 $$dir/safest_torque.h5 --arm both \
	    --label "no constraints" --label paper --label safest --label "as chosen (torque norm)" \
	    --baseline paper --out $$dir/compare --overwrite > /dev/null; \
	  cp $$dir/compare/compare.png docs/figures/robots-$$arm.png; \
	done; \
	$(INCLUDE) docs/robots.in.md > docs/robots.md; \
	echo "make robots-report: $(ROB)/*/compare/, docs/robots.md"

# The human (docs/human.md): the paper's 50 scenarios with the paper's limits and with those of three
# ISO/TS 15066 body regions (clamped; hands and chest also free), the standing human of body parts (on
# the paper's scenarios and on a search of its own, which rejects starts inside the human), and the
# human walking toward the robot at 0.5 and 1.6 m/s; each with no constraints, the paper's and
# configs/safest.yaml's, the standing and walking humans also with the combination as it was chosen
# (configs/ablation/safest_torque.yaml: the torque norm and the force normal guard), the standing human of its
# own search also without safest's early force rows (docs/heldout.md's candidate); one compare table per
# scenario set, and the body-region tables.
HUM     := results/human
HS      := configs/human_study
REGIONS := hands_clamped chest_clamped skull_clamped hands_free chest_free
#: The scenarios docs/human.md shows (three digits, as safeqp show names its files).
SHOW_STANDING := 014
SHOW_WALKING  := 024

human: $(STAMP)
	@set -e; start=$$(date +%s); mkdir -p $(HUM)/paper $(HUM)/standing $(HUM)/walk_0.5 $(HUM)/walk_1.6; \
	$(BIN)/safeqp find-scenarios configs/paper.yaml --out $(HUM)/paper/scenarios.h5 --overwrite; \
	$(BIN)/safeqp run --overwrite -s $(HUM)/paper/scenarios.h5 -c configs/paper.yaml -o $(HUM)/paper/paper.h5; \
	$(RUN) -s $(HUM)/paper/scenarios.h5 -c configs/safest.yaml -o $(HUM)/paper/paper_safest.h5; \
	for r in $(REGIONS) standing; do \
	  $(BIN)/safeqp run --overwrite -s $(HUM)/paper/scenarios.h5 -c $(HS)/$$r.yaml -o $(HUM)/paper/$$r.h5; \
	  $(RUN) -s $(HUM)/paper/scenarios.h5 -c $(HS)/$${r}_safest.yaml -o $(HUM)/paper/$${r}_safest.h5; \
	done; \
	$(RUN) -s $(HUM)/paper/scenarios.h5 -c $(HS)/standing_safest_torque.yaml -o $(HUM)/paper/standing_safest_torque.h5; \
	for set in standing walk_0.5 walk_1.6; do \
	  dir=$(HUM)/$$set; \
	  $(BIN)/safeqp find-scenarios $(HS)/$$set.yaml --out $$dir/scenarios.h5 --overwrite; \
	  $(BIN)/safeqp run --overwrite -s $$dir/scenarios.h5 -o $$dir/run.h5; \
	  $(RUN) -s $$dir/scenarios.h5 -c $(HS)/$${set}_safest.yaml -o $$dir/safest.h5; \
	  $(RUN) -s $$dir/scenarios.h5 -c $(HS)/$${set}_safest_torque.yaml -o $$dir/safest_torque.h5; \
	done; \
	$(RUN) -s $(HUM)/standing/scenarios.h5 -c $(HS)/standing_whole_force.yaml -o $(HUM)/standing/safest_whole_force.h5; \
	$(RUN) -s $(HUM)/standing/scenarios.h5 -c $(HS)/standing_barrier.yaml -o $(HUM)/standing/speed_barrier.h5; \
	$(RUN) -s $(HUM)/standing/scenarios.h5 -c $(HS)/standing_without_precontact.yaml \
	  -o $(HUM)/standing/without_precontact.h5; \
	$(REPORT) human-report; \
	echo "make human: $$(( $$(date +%s) - start )) s -> $(HUM)/*/compare/, docs/human.md"

# The tables, figures and page of make human from its run files (seconds; no simulation). The animations
# take the robot of the study's YAML, so that run files made in another checkout draw too.
human-report: $(STAMP)
	@set -e; $(call needs,$(foreach r,paper $(REGIONS) standing,$(HUM)/paper/$(r).h5 $(HUM)/paper/$(r)_safest.h5) \
	  $(HUM)/paper/standing_safest_torque.h5 $(foreach s,standing walk_0.5 walk_1.6,$(HUM)/$(s)/run.h5 \
	  $(HUM)/$(s)/safest.h5 $(HUM)/$(s)/safest_torque.h5) $(HUM)/standing/safest_whole_force.h5 \
	  $(HUM)/standing/speed_barrier.h5 $(HUM)/standing/without_precontact.h5,human); \
	mkdir -p docs/figures; \
	$(BIN)/safeqp compare $(foreach r,paper $(REGIONS),$(HUM)/paper/$(r).h5 $(HUM)/paper/$(r)_safest.h5) --arm both \
	  $(foreach r,paper $(REGIONS),--label "$(r): none" --label "$(r): paper" --label "$(r): safest") \
	  --baseline "paper: paper" --out $(HUM)/paper/compare --overwrite > /dev/null; \
	cp $(HUM)/paper/compare/compare.png docs/figures/human-regions.png; \
	$(BIN)/safeqp compare $(HUM)/paper/standing.h5 $(HUM)/paper/standing_safest.h5 \
	  $(HUM)/paper/standing_safest_torque.h5 --arm both --label "standing: none" --label "standing: paper" \
	  --label "standing: safest" --label "standing: as chosen (torque norm)" --baseline "standing: paper" \
	  --out $(HUM)/paper/compare_standing --overwrite > /dev/null; \
	$(BIN)/safeqp compare $(HUM)/standing/run.h5 $(HUM)/standing/safest.h5 $(HUM)/standing/safest_whole_force.h5 \
	  $(HUM)/standing/speed_barrier.h5 $(HUM)/standing/safest_torque.h5 $(HUM)/standing/without_precontact.h5 \
	  --arm both --label "standing: none" \
	  --label "standing: paper" --label "standing: safest" --label "standing: safest, whole force" \
	  --label "standing: speed barrier" --label "standing: as chosen (torque norm)" \
	  --label "standing: safest without precontact" --baseline "standing: paper" --out $(HUM)/standing/compare \
	  --overwrite > /dev/null; \
	for set in walk_0.5 walk_1.6; do \
	  $(BIN)/safeqp compare $(HUM)/$$set/run.h5 $(HUM)/$$set/safest.h5 $(HUM)/$$set/safest_torque.h5 --arm both \
	    --label "$$set: none" --label "$$set: paper" --label "$$set: safest" --label "$$set: as chosen (torque norm)" \
	    --baseline "$$set: paper" --out $(HUM)/$$set/compare --overwrite > /dev/null; \
	done; \
	for run in standing/run standing/safest; do \
	  $(BIN)/safeqp analyze $(HUM)/$$run.h5 --out $(HUM)/$$run-analysis --overwrite > /dev/null; \
	  sed -n '/^## Body regions/,/^Each region against/p' $(HUM)/$$run-analysis/tables.md \
	    | sed 's/^## /#### /' > $(HUM)/$$run-analysis/regions.md; \
	done; \
	$(BIN)/safeqp show $(HUM)/standing/safest.h5 --scenario $(SHOW_STANDING) -c $(HS)/standing_safest.yaml \
	  --out $(HUM)/show --overwrite > /dev/null; \
	$(BIN)/safeqp show $(HUM)/walk_1.6/run.h5 --scenario $(SHOW_WALKING) -c $(HS)/walk_1.6.yaml --out $(HUM)/show \
	  --overwrite > /dev/null; \
	cp $(HUM)/show/scenario-$(SHOW_STANDING)-dashboard.png docs/figures/human-standing-dashboard.png; \
	cp $(HUM)/show/scenario-$(SHOW_STANDING).gif docs/figures/human-standing.gif; \
	cp $(HUM)/show/scenario-$(SHOW_WALKING).gif docs/figures/human-walking.gif; \
	$(INCLUDE) docs/human.in.md > docs/human.md; \
	echo "make human-report: $(HUM)/*/compare/, docs/human.md"

bench: $(STAMP)
	$(BIN)/safeqp bench

clean:
	rm -rf $(VENV) results/*.h5 results/analysis
