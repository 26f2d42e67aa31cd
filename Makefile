# fgs: every command a user or CI needs. `make demo` and `make test` work on a fresh machine.
SHELL := /bin/bash
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
FGS := $(BIN)/fgs
STAMP := $(VENV)/.installed
ART := artifacts
OBJECTS := bunny plane waschmittel cup spoon milk_box
SIZES := r1 r2
DEMO_OBJECT ?= bunny
DEMO_SIZE ?= r1
DEMO_RUNS ?= 20
HAND := barrett_bh8_282

.PHONY: venv data demo test test-fast fuzz bench lint clean reproduce extract hierarchy reach plan realize eval urdf batch hold hold-seeds seeds
.DEFAULT_GOAL := demo

# --- set-up -------------------------------------------------------------------------------
venv: $(STAMP)
$(STAMP): pyproject.toml
	@bash .ci/system-deps
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

OBJECT_FILES := data/objects/bunny.ply $(foreach o,plane waschmittel cup spoon milk_box,data/objects/$(o).stl)
data: $(OBJECT_FILES)
data/objects/%.ply: | $(STAMP)
	$(FGS) data fetch $*
data/objects/%.stl: | $(STAMP)
	$(FGS) data fetch $*

# --- pipeline file targets: artifacts/<object>/<size>/<stage>.h5 -------------------------
$(ART)/hands/$(HAND).urdf: data/hands/$(HAND).yaml | $(STAMP)
	$(FGS) hand urdf $(HAND) -o $@
urdf: $(ART)/hands/$(HAND).urdf

$(ART)/hands/$(HAND)/reach.h5: data/hands/$(HAND).yaml pipeline.yaml | $(STAMP)
	$(FGS) reach --hand $(HAND) -o $@ --record $(@:.h5=.rrd)
reach: $(ART)/hands/$(HAND)/reach.h5

.SECONDEXPANSION:
$(ART)/%/fingertips.h5: pipeline.yaml $$(filter data/objects/$$(firstword $$(subst /, ,$$*)).%,$(OBJECT_FILES)) | $(STAMP)
	$(FGS) extract $(firstword $(subst /, ,$*)) --fingertip $(lastword $(subst /, ,$*)) -o $@ --record $(@:.h5=.rrd)

$(ART)/%/hierarchy.h5: $(ART)/%/fingertips.h5 pipeline.yaml
	$(FGS) hierarchy $< -o $@ --record $(@:.h5=.rrd)

$(ART)/%/plans.h5: $(ART)/%/hierarchy.h5 $(ART)/hands/$(HAND)/reach.h5 pipeline.yaml
	$(FGS) plan $< $(ART)/hands/$(HAND)/reach.h5 -o $@ --runs $(DEMO_RUNS) --record $(@:.h5=.rrd)

$(ART)/%/grasps.h5: $(ART)/%/plans.h5 data/hands/$(HAND).yaml pipeline.yaml
	$(FGS) realize $< -o $@ --record $(@:.h5=.rrd)

DEMO_DIR := $(ART)/$(DEMO_OBJECT)/$(DEMO_SIZE)
extract: $(DEMO_DIR)/fingertips.h5
hierarchy: $(DEMO_DIR)/hierarchy.h5
plan: $(DEMO_DIR)/plans.h5
realize: $(DEMO_DIR)/grasps.h5

# --- the two headline commands -------------------------------------------------------------
# The whole pipeline on the demo object: extract, hierarchy, reach, plan, realize; then the table.
demo: data $(DEMO_DIR)/grasps.h5
	@$(BIN)/python -m fgs.demo $(DEMO_DIR) $(ART)/hands/$(HAND)/reach.h5

test: $(STAMP)
	$(BIN)/python -m pytest

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

# The catalogue (or BATCH_OBJECTS: names, files, directories, globs) through the pipeline on a
# LocalCluster of BATCH_WORKERS processes; reruns skip fresh artifacts (docs/batch.md).
BATCH_OBJECTS ?= $(OBJECTS)
BATCH_WORKERS ?= 2
BATCH_RUNS ?= $(DEMO_RUNS)
batch: data | $(STAMP)
	OMP_NUM_THREADS=1 $(FGS) batch $(BATCH_OBJECTS) -o $(ART)/batch --runs $(BATCH_RUNS) --workers $(BATCH_WORKERS)

# The long fuzz profile (tests/test_fuzz.py; `make test` runs the quick one): 300 cases per target.
fuzz: $(STAMP)
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest tests/test_fuzz.py --hypothesis-profile=fuzz

# --- benchmarks, reproduction, hygiene -----------------------------------------------------
bench: data | $(STAMP)
	$(BIN)/python -m fgs.bench --out $(ART)/bench/bench.json

# Every experiment of the paper (docs/CONVENTIONS.md §8), JOBS at a time, then REPORT.md with the runtime.
# The shared upstream artifacts (reach set, hand URDF) are built once before the experiments
# start, which reuse them. Each experiment runs at the count of the versioned report
# (docs/report/REPORT.md): RUNS_<experiment> runs per object, size and method (tolerance: grasps
# per object; partial: runs with up to PARTIAL_VIEWS views each). EVAL_RUNS=N runs every
# experiment N times instead (EVAL_RUNS=5: a quick check of the whole chain). Measured in
# docs/eval.md ("make reproduce").
# Longest first, so that JOBS processes finish together.
REPORT_DIR := $(ART)/report
EXPERIMENTS := ablation table noisy partial tolerance curves
JOBS ?= 2
RUNS_table ?= 100
RUNS_noisy ?= 100
RUNS_partial ?= 30
RUNS_tolerance ?= 30
RUNS_ablation ?= 30
RUNS_curves ?= 5
PARTIAL_VIEWS ?= 3
EVAL_ARGS_partial = --views $(PARTIAL_VIEWS)
reproduce: data $(ART)/hands/$(HAND)/reach.h5 $(ART)/hands/$(HAND).urdf | $(STAMP)
	@start=$$(date +%s); \
	$(MAKE) --no-print-directory -j$(JOBS) $(EXPERIMENTS:%=$(REPORT_DIR)/%.h5) || exit 1; \
	secs=$$(( $$(date +%s) - start )); \
	$(FGS) eval report $(REPORT_DIR) --runtime $$secs && \
	echo "make reproduce: experiments took $$((secs / 60)) min $$((secs % 60)) s ($(JOBS) jobs)"

# The dynamic hold test (docs/hold.md) of HOLD_OBJECTS at HOLD_SIZE, DEMO_RUNS runs each, into the
# report directory, then REPORT.md again with its hold section. `make reproduce` does not run it
# (it needs the pipeline's grasps.h5 per object). Measured on the shared 2-core machine with
# DEMO_RUNS=24: 5.6 min with the six objects' pipeline, of which the hold test 92 s at 50 solver
# iterations (404 s at the default 500, eighth session; HOLD_SWEEP=1 runs 8x more); the first
# run also decomposes the meshes (V-HACD, cached per mesh: 0.2-50 s each, ~2 min in all).
# Every pass is a Dask task on a LocalCluster of HOLD_WORKERS processes (1: in this process).
HOLD_OBJECTS ?= bunny plane waschmittel cup milk_box spoon
HOLD_SIZE ?= r1
HOLD_WORKERS ?= 2
HOLD_FILES := $(HOLD_OBJECTS:%=$(ART)/%/$(HOLD_SIZE)/grasps.h5)
hold: data $(HOLD_FILES) | $(STAMP)
	OMP_NUM_THREADS=1 $(FGS) eval hold $(HOLD_FILES) -o $(REPORT_DIR) --workers $(HOLD_WORKERS) $(if $(HOLD_SWEEP),--sweep)
	$(FGS) eval report $(REPORT_DIR)

# The hold test with each object's pipeline built at other root seeds (docs/hold.md, "The spoon
# at other seeds"): extract, hierarchy, plan (DEMO_RUNS runs) and realize of HOLD_OBJECTS at
# HOLD_SIZE with `--set seed=S`, on the default seed's reach set, into
# $(REPORT_DIR)/hold-seed-S/<object>/, then `fgs eval hold` of those grasps into
# $(REPORT_DIR)/hold-seed-S (hold.csv). Measured with DEMO_RUNS=24: 14.5 min for seeds 8 and 9 on the
# shared 2-core machine.
HOLD_SEEDS ?= 8 9
hold-seeds: data $(ART)/hands/$(HAND)/reach.h5 | $(STAMP)
	@for s in $(HOLD_SEEDS); do \
	  d=$(REPORT_DIR)/hold-seed-$$s; files=; \
	  for o in $(HOLD_OBJECTS); do \
	    mkdir -p $$d/$$o && \
	    $(FGS) extract $$o --fingertip $(HOLD_SIZE) -o $$d/$$o/fingertips.h5 --set seed=$$s && \
	    $(FGS) hierarchy $$d/$$o/fingertips.h5 -o $$d/$$o/hierarchy.h5 --set seed=$$s && \
	    $(FGS) plan $$d/$$o/hierarchy.h5 $(ART)/hands/$(HAND)/reach.h5 -o $$d/$$o/plans.h5 \
	      --runs $(DEMO_RUNS) --set seed=$$s && \
	    $(FGS) realize $$d/$$o/plans.h5 -o $$d/$$o/grasps.h5 --set seed=$$s || exit 1; \
	    files="$$files $$d/$$o/grasps.h5"; \
	  done; \
	  OMP_NUM_THREADS=1 $(FGS) eval hold $$files -o $$d --workers $(HOLD_WORKERS) || exit 1; \
	done

# Fig. 6 at several root seeds, one table each in $(REPORT_DIR)/seed-S (docs/eval.md, "Other
# seeds"): a seed changes the cloud's sampling, the units, the reach set (built per seed and
# cached in that directory), the plans and the realization. RUNS_table (100) runs per row, or
# EVAL_RUNS. Measured at 100 runs: ~4 min per seed alone on the 2-core machine.
# `fgs eval report` then adds the tables side by side to $(REPORT_DIR)/REPORT.md ("Fig. 6 at
# several seeds") and $(REPORT_DIR)/seeds.csv.
SEEDS ?= 7 8 9
seeds: data | $(STAMP)
	@for s in $(SEEDS); do \
	  OMP_NUM_THREADS=1 $(FGS) eval table -o $(REPORT_DIR)/seed-$$s --runs $(or $(EVAL_RUNS),$(RUNS_table)) --set seed=$$s || exit 1; \
	done
	$(FGS) eval report $(REPORT_DIR)

$(REPORT_DIR)/%.h5: FORCE | $(STAMP)
	OMP_NUM_THREADS=1 $(FGS) eval $* -o $(REPORT_DIR) --runs $(or $(EVAL_RUNS),$(RUNS_$*)) $(EVAL_ARGS_$*)

.PHONY: FORCE
FORCE:

# Keep every stage's artifact: the pattern chain would otherwise delete fingertips.h5,
# hierarchy.h5 and plans.h5 as intermediates once grasps.h5 is written (make hold did).
.SECONDARY:

lint: $(STAMP)
	$(BIN)/ruff check stages tests

clean:
	rm -rf $(ART)/* .pytest_cache .ruff_cache
