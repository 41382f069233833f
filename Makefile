# Set up, test and benchmark the toolkit. `make setup` is idempotent; `make test` and `make bench` run it first.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

SEEDS ?= 0 1 2 3 4
PROFILE ?= cpu
ADAPT ?= 1  # 1: each teacher's adaptation stored after its training (`lab train --adapt`), for `lab distill`
CONFIGS := baseline no_aux with_aux

.PHONY: setup test test-fast test-warp demo bench bench-env bench-stand bench-learn bench-report bench-replay actuator-net results-page results-check map-page results-mini clean $(CONFIGS)

setup: $(STAMP)

# torch first: 2.13.0 is the CPU wheel on this disk; letting a dependency pull torch would fetch a CUDA build.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

# Two test processes, a module each at a time (--dist loadfile: a module's fixtures stay in one process);
# TEST_WORKERS=0 runs the suite in this process.
TEST_WORKERS ?= 2

test: setup
	MLFLOW_DISABLE_TELEMETRY=true $(PY) -m pytest -q --durations=12 -m "not warp" -n $(TEST_WORKERS) --dist loadfile

# The edit loop: everything but the end-to-end tests marked slow (pyproject.toml's markers).
test-fast: setup
	MLFLOW_DISABLE_TELEMETRY=true $(PY) -m pytest -q -x -m "not warp and not slow" -n $(TEST_WORKERS) --dist loadfile

# RESULTS.md from the committed study: regenerate its numbers (and results/cpu-paper/report), or check them
# (exit 1 naming each block that differs from the report of results/cpu-paper).
RESULTS_FROM = --all --from results/cpu-paper
results-page: setup
	MLFLOW_DISABLE_TELEMETRY=true $(PY) -m lab.cli report $(RESULTS_FROM) --out results/cpu-paper/report --update-md RESULTS.md
results-check: setup
	MLFLOW_DISABLE_TELEMETRY=true $(PY) -m lab.cli report $(RESULTS_FROM) --out $$(mktemp -d) --no-video --check-md RESULTS.md
	MLFLOW_DISABLE_TELEMETRY=true $(PY) -m lab.cli report --study dyn_coeffs --out $$(mktemp -d) --check-md docs/coefficient_map.md
# docs/coefficient_map.md from the committed map (results/cpu-dyn-coeffs and the folders it reuses)
map-page: setup
	MLFLOW_DISABLE_TELEMETRY=true $(PY) -m lab.cli report --study dyn_coeffs --out results/cpu-dyn-coeffs/report --update-md docs/coefficient_map.md
# RESULTS.md's test fixture: the study's pipeline at smoke scale (tests/fixtures/make_results_mini.py, ~2 min)
results-mini: setup
	MLFLOW_DISABLE_TELEMETRY=true $(PY) tests/fixtures/make_results_mini.py

# The MuJoCo Warp backend against the batch backend on warp's CPU device (issue 14): installs the GPU extra
# (mujoco-warp, warp-lang; no CUDA needed) and keeps warp's compiled kernels in data/warp-cache (the first
# run compiles for ~5 minutes, later ones load them in seconds).
test-warp: setup
	$(PY) -m pip install -q -e '.[test,gpu]'
	MLFLOW_DISABLE_TELEMETRY=true WARP_CACHE_PATH=$(CURDIR)/data/warp-cache $(PY) -m pytest -q -m warp tests/test_warp_backend.py

# `make demo`: install, train the three configurations briefly, evaluate, write the report.
demo: setup
	$(VENV)/bin/lab demo

bench: bench-env bench-stand bench-report bench-replay

bench-env: setup
	$(VENV)/bin/lab bench env --envs 1024 --terrain flat --seconds 20 --json
	$(VENV)/bin/lab bench env --envs 1024 --terrain rough --seconds 20 --json
	$(VENV)/bin/lab bench env --envs 1024 --terrain flat --seconds 10 --threads 1 --json

# `make baseline no_aux with_aux [SEEDS="0 1"] [PROFILE=cpu] [ADAPT=0]`: the paper's configurations over seeds,
# each teacher then adapted for its students (lab adapt; ADAPT=0: not).
$(CONFIGS): setup
	@for seed in $(SEEDS); do \
		echo "== $@ seed $$seed profile $(PROFILE)"; \
		$(VENV)/bin/lab train --config $@ --seed $$seed --profile $(PROFILE) $(if $(filter 1,$(ADAPT)),--adapt) || exit $$?; \
	done

# Terminations of untrained (noise) actions by joint damping, COM range and noise: why learning is slow.
bench-stand: setup
	$(PY) benchmarks/stand_probe.py

bench-report: setup
	$(PY) benchmarks/bench_report.py

bench-replay: setup
	$(PY) benchmarks/bench_replay.py

# One cpu-profile training per configuration; its last checkpoint walk-checked at evaluation seeds 0-2
# (--every 100: of the ~16 saved checkpoints only the last; --every 1 checks them all, ~3x16 walk-checks).
bench-learn: setup
	$(VENV)/bin/lab bench learn --profile cpu --every 100 --eval-seeds 0,1,2 --protocol-robots 64

# Rebuild the actuator net shipped in the package from reference-plant logs (reproducible, seeded).
actuator-net: setup
	$(VENV)/bin/lab actuator generate --out data/actuator/reference_plant.parquet --seconds 60 --envs 16 --seed 0
	$(VENV)/bin/lab actuator fit --log data/actuator/reference_plant.parquet --out trainers/actuator/assets/go2_actuator_net.pt --seed 0

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
