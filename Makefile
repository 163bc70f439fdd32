# Bootstraps a local virtualenv on a fresh machine, then runs the job asked for.
#   make test    - the test suite (what CI runs)
#   make test-cpu-paths - the bit-for-bit tests again on the code paths of other CPUs (CI)
#   make train   - train the default agent and compare it with the analytic baselines
#   make bench   - throughput/memory benchmarks (benchmarks/bench.py)
#   make paper   - reproduce the paper's Section 4 (baselines.evaluate --paper)
#   make docs    - build the documentation site into docs/_build/html (warnings are errors)
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test test-cpu-paths train bench paper docs lint clean

$(STAMP): pyproject.toml constraints-cpu.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints-cpu.txt -e ".[train,dev,render,zoo,sweep,jax,docs]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile

# The tests whose results must hold bit for bit on every x86-64 CPU, run again as an
# AVX2-only CPU runs them (numpy's AVX2 loops, OpenBLAS's Haswell kernels, the compiled
# step at 256 bits), then with the compiled step at 128 bits (SSE2).
CPU_PATH_TESTS := tests/gym_suspension/test_road_determinism.py \
	tests/gym_suspension/test_synthesis_speed.py tests/gym_suspension/test_vehicle_kernel.py \
	tests/gym_suspension/test_kernel.py tests/gym_suspension/test_vector.py \
	tests/gym_suspension/test_vehicle_envs.py
AVX2 := NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR" OPENBLAS_CORETYPE=Haswell

test-cpu-paths: $(STAMP)
	$(AVX2) GYM_SUSPENSION_VECTOR_WIDTH=256 $(PY) -m pytest -q -p no:cacheprovider -n 2 --dist loadfile $(CPU_PATH_TESTS)
	GYM_SUSPENSION_VECTOR_WIDTH=128 $(PY) -m pytest -q -p no:cacheprovider -n 2 --dist loadfile $(CPU_PATH_TESTS)

train: $(STAMP)
	$(PY) train.py $(ARGS)

bench: $(STAMP)
	$(PY) benchmarks/bench.py $(ARGS)

paper: $(STAMP)
	$(PY) -m baselines.evaluate --paper --out results/paper $(ARGS)

docs: $(STAMP)
	$(PY) -m sphinx -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache docs/_build
