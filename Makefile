# synpipe: `make demo` and `make test` do all the set-up on a fresh machine.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: install demo test tables bench lint clean reproduce reproduce-check

$(STAMP): pyproject.toml
	@echo "installing synpipe and its dependencies (torch, gpytorch, mujoco, dask, ...) into $(VENV):"
	@echo "about 2 min the first time on 2 cores (pip runs with -q: no output meanwhile)"
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	@# PYTHONWARNINGS: setuptools' editable build prints a banner about same-named folders (the
	@# checkout is that folder, on purpose); warnings of an install without -e are not hidden
	PYTHONWARNINGS=ignore $(BIN)/python -m pip install -q -e '.[dev,all]'
	touch $(STAMP)
	@echo "installed into $(VENV)"

install: $(STAMP)

# The robot hands' URDFs are read from ../shared (the SVH's is GPL, never copied here); without
# them the demo leaves out the datasets retargeted onto those hands.
HANDS := ../shared/data/real/reference/robot_hands
DEMO_WITHOUT := $(if $(wildcard $(HANDS)/schunk_svh/schunk_svh_hand_right.urdf),,--without kinect_svh \
	--without grasps_svh --without vmp_svh --without kinect_shadow --without kinect_allegro)

## demo: write the small demo corpus and run every stage; report in reports/demo/
demo: $(STAMP)
	$(BIN)/synpipe demo --size small --out data/raw/demo
	@$(if $(DEMO_WITHOUT),echo "note: $(HANDS) is absent: the URDF hand datasets are left out")
	$(BIN)/synpipe run --config configs/demo.yaml $(DEMO_WITHOUT)

## test: the whole test suite, on two workers (a test file stays on one worker: the end-to-end
## demo run of tests/test_pipeline_e2e.py is built once).  That file is named first so that it
## starts at once, the longest job first, while the other worker takes the rest
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --durations=15 tests/test_pipeline_e2e.py tests

## tables: regenerate tests/expected/ from the small demo corpus (review the diff)
tables: $(STAMP)
	$(BIN)/python tests/expected_tables.py --write

## bench: reports/bench/{foundation,robots,whole_motions,neural,vae_widths,executor,grasp,startup}.json: the
## full corpus, CLIK, DTW alignment, MFPCA, VAE training / smoothness / geodesics against the peer
## baselines, the VAE layer-width search, the Dask executor against the serial one, and the grasp
## simulation (grasps per second, the share inside mj_step, ε against a bare scipy hull), and the
## command line's start-up (CPU s of --version, --help, inspect FILE beside a bare python)
bench: $(STAMP)
	PYTHONWARNINGS=ignore $(BIN)/python -m pip install -q -e '.[dev,bench]'
	$(BIN)/python bench/foundation.py
	$(BIN)/python bench/robots.py
	$(BIN)/python bench/whole_motions.py
	$(BIN)/python bench/neural.py
	$(BIN)/python bench/vae_widths.py
	$(BIN)/python bench/executor.py
	$(BIN)/python bench/grasp.py
	$(BIN)/python bench/startup.py

## check-install: pip install . into a clean venv under /tmp with no extras, then, outside the
## clone, the demo corpus and a PCA-only `synpipe run --raw` (needs the package index; not in `make test`)
.PHONY: check-install
check-install:
	.ci/check_install.sh

## reproduce: the five seed configs (configs/seed00N.yaml) at the papers' settings on the full demo
## corpus, then reports/reproduction/index.html beside the papers' numbers (hours on 2 cores:
## docs/reproduction.md)
reproduce: $(STAMP)
	test -d data/raw/demo_full || $(BIN)/synpipe demo --size full --out data/raw/demo_full
	$(BIN)/synpipe reproduce

## reproduce-check: the seed configs CI affords (tests/expected/reproduce/tolerances.yaml) on the small
## corpus with fewer epochs, compared with tests/expected/reproduce/small.csv
reproduce-check: $(STAMP)
	$(BIN)/synpipe demo --size small --out data/raw/demo
	$(BIN)/python tests/expected_reproduce.py

lint: $(STAMP)
	$(BIN)/ruff check synpipe tests bench
	$(BIN)/mypy synpipe

clean:
	rm -rf data/processed reports/demo reports/bench
