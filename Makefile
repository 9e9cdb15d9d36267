# ctrl-bench developer targets. `make install` builds .venv/; everything else uses it.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test lint bench bench-compare reproduce reproduce-deep reproduce-deep-fast reproduce-engine-check reproduce-car reproduce-beyond reproduce-epidemic reproduce-calibration tables demo docs clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	# torch first, pinned: its CPU build; anything unpinned pulls a multi-GB CUDA build.
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e '.[dev,ray,docs,video,tb,tune]'
	touch $(STAMP)

# the suite on TEST_JOBS processes (pytest-xdist; TEST_JOBS=0: in this process alone)
TEST_JOBS ?= 2
test: install
	$(BIN)/python -m pytest -n $(TEST_JOBS)

lint: install
	$(BIN)/ruff check ctrl_bench hydra_plugins tests bench results
	$(BIN)/ruff format --check ctrl_bench hydra_plugins tests bench results

bench: install
	$(BIN)/python bench/bench_engines.py
	$(BIN)/python bench/bench_ctdqn.py
	$(BIN)/python bench/bench_deep_engine.py
	$(BIN)/python bench/bench_carracing.py
	$(BIN)/python bench/bench_epidemic.py
	$(BIN)/python bench/bench_cli.py

# The fast engines and CT-DQN's overhead of this checkout against commit REV, side by side.
bench-compare: install
	$(BIN)/python bench/compare_revisions.py $(REV) --lockstep

# Full-scale Tables 5.1-5.4 (S=10, E=10000, N=400, every row) into results/tabular/, and the
# Chapter 4 mpQL study (S=10, E=1000, N=1500) into results/mpql/: train, pack, build.
reproduce: install
	bash results/reproduce_tabular.sh
	bash results/reproduce_mpql.sh

# Rebuild every committed table and figure from the runs committed under results/.
tables: install
	bash results/build_tabular.sh
	bash results/build_mpql.sh
	bash results/build_deep.sh
	bash results/build_herding.sh
	bash results/build_carracing.sh
	bash results/build_beyond.sh
	bash results/build_tutor_quality.sh
	bash results/build_epidemic.sh
	bash results/build_calibration.sh
	bash results/build_claims.sh
	$(BIN)/python results/statistics_coverage.py --output results/statistics/coverage.md
	$(BIN)/python results/statistics_power.py --output results/statistics/power.md

# Tables 5.5-5.8 (DQN / CT-DQN) on the reference engine (stable-baselines3): minutes for the
# pendulum, hours of CPU for the lander.
reproduce-deep: install
	bash results/reproduce_deep.sh

# Tables 5.5-5.8 at the thesis's scale on the fast deep engine (under half an hour on 2 cores).
reproduce-deep-fast: install
	bash results/reproduce_deep_fast.sh

# The fast deep engine against the reference: the deep pendulum, S = 10, E = 100, on both.
reproduce-engine-check: install
	bash results/reproduce_engine_check.sh

# Chapter 6: Table 6.2 at 10,000 samples for every reading of the thesis's gaps (minutes).
reproduce-epidemic: install
	bash results/reproduce_epidemic.sh

# The pre-registered calibration of the tabular QL rows and its held-out test (about 30 minutes;
# results/tabular/calibration/PROTOCOL.md).
reproduce-calibration: install
	bash results/reproduce_calibration.sh

# Beyond the thesis: CartPole-v1 and MountainCar-v0 with their tutors, S = 5 (about 30 minutes).
reproduce-beyond: install
	bash results/reproduce_beyond.sh

# Car racing from pixels, Tables 5.9-5.10 (SCALE=full, the default: many CPU-hours, resumable;
# SCALE=reduced: about an hour).
reproduce-car: install
	SCALE=$(or $(SCALE),full) bash results/reproduce_carracing.sh

# A small but real experiment (about a minute): QL, CTQL, pCTQL; prints Table 5.1.
demo: install
	$(BIN)/ctrl-bench run experiment=demo out=runs/demo
	$(BIN)/ctrl-bench table 5.1 --runs runs/demo --paper

# The documentation site (mkdocs.yml, docs/) into site/; a warning fails it.
docs: install
	$(BIN)/mkdocs build --strict

clean:
	rm -rf runs multirun .pytest_cache .ruff_cache
