# hyperjax: `make test` (`make test-all`), `make pretrain`, `make transfer DIR=-x`, `make sweep`,
# `make figures`.
# Every target creates .venv if missing. On a machine that already has the dependencies (the
# offline GPU machine) use `make <target> PY_RUN=python3` to skip the venv.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed
PY_RUN ?= $(VENV)/bin/python
DEPS := $(if $(filter $(VENV)/bin/python,$(PY_RUN)),$(STAMP),)

# Options of `make pretrain` / `make transfer`, passed on when set.
opt = $(if $(value $(1)),$(2) $(value $(1)),)
COMMON = $(call opt,PRESET,--preset) $(call opt,SEEDS,--seeds) $(call opt,STEPS,--steps) \
         $(call opt,OUT,--out) $(call opt,RESUME,--resume) $(call opt,CKPT_EVERY,--ckpt-every) \
         $(call opt,COMPILE_CACHE,--compile-cache) $(call opt,TIME_LIMIT,--time-limit) \
         $(call opt,TARGET,--target-return) $(call opt,TARGET_CHECK,--target-check) \
         $(call opt,FINAL_EPISODES,--final-eval-envs) \
         $(if $(FORCE),--force,) $(if $(QUIET),--quiet,) $(if $(DETERMINISTIC),--deterministic,) \
         $(ARGS)

.PHONY: test test-all pretrain transfer transfer-all sweep figures bench render evaluate osmesa clean

$(STAMP): pyproject.toml
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install -q --upgrade pip
	$(VENV)/bin/python -m pip install -q -e '.[test]'
	@touch $(STAMP)

# Test files run in TEST_WORKERS processes (pytest-xdist, a test extra), each file's tests in one
# process so its module fixtures are built once; the processes share one JAX compilation cache
# (tests/conftest.py), which also puts the costliest files first (xdist's own order, by number
# of tests, is off). TEST_WORKERS=0, or a Python without xdist, runs them in one process.
# Three on this project's 2-core CPU: a test's single-threaded phases (tracing, starting a
# process, writing files) leave a core idle that a third fills (2026-12-14: the suite in 12 min
# 28 s with three, 13 min 49 s with two, in the same tree but for two merged tests).
TEST_WORKERS ?= 3
# `make test` (CI's command) leaves out the tests marked `tools`: eleven end-to-end runs of
# experiments/ probes and diagnostics on tiny cases (compile_probe, xla_probe, gpu_tune,
# gpu_session's stage 3, profile_update, eval_programs, episode_ends, perturb_llp,
# critic_gradients), ~19% of the suite's time; bench.py's tiny run stays in. The whole suite took
# 14 min 50 s of pytest (16 min 06 s for `bash .ci/run`) in a fresh clone on 2026-12-25 at
# ~10:47 UTC, past CI's 15 minutes. `make test-all` runs every test.
TEST_MARK ?= not tools
test: $(DEPS) osmesa
	$(PY_RUN) -m pytest -q --durations=15 $(if $(TEST_MARK),-m "$(TEST_MARK)",) $(if $(filter-out 0,$(TEST_WORKERS)),$(shell $(PY_RUN) -c 'import xdist' 2>/dev/null && printf -- '-n %s --dist loadfile --no-loadscope-reorder' $(TEST_WORKERS)),) tests

test-all:
	$(MAKE) test TEST_MARK=

pretrain: $(DEPS)
	$(PY_RUN) -m hyperjax pretrain $(COMMON) $(call opt,TRACE_CACHE,--trace-cache)

transfer: $(DEPS)
	$(PY_RUN) -m hyperjax transfer --dir '$(DIR)' $(call opt,METHOD,--method) $(call opt,LLP,--llp) \
	  $(call opt,MOD,--modulation) $(call opt,LEVELS,--levels) $(call opt,ANCHOR,--actor-anchor) \
	  $(COMMON)

transfer-all: $(DEPS)
	$(PY_RUN) -m hyperjax transfer --dir all $(if $(METHOD),--method $(METHOD),--method all) \
	  $(call opt,LLP,--llp) $(call opt,ANCHOR,--actor-anchor) $(COMMON)

sweep: $(DEPS)
	$(PY_RUN) experiments/sweep.py $(call opt,PRESET,--preset) $(call opt,SEEDS,--seeds) \
	  $(call opt,STEPS,--steps) $(call opt,OUT,--out) $(ARGS)

figures: $(DEPS)
	$(PY_RUN) -m hyperjax figures $(call opt,RUNS,--runs) $(call opt,OUT,--out) $(ARGS)

bench: $(DEPS)
	$(PY_RUN) experiments/bench.py $(ARGS)

# MuJoCo's offscreen renderer on a CPU needs OSMesa (Debian's libosmesa6); on a GPU, EGL.
osmesa: $(DEPS)
	@$(PY_RUN) -c "import ctypes.util, sys; sys.exit(ctypes.util.find_library('OSMesa') is None)" || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && apt-get install -y -qq libosmesa6 >/dev/null; \
	  else echo "render: OSMesa is missing: run 'sudo apt-get install -y libosmesa6' (not needed on a GPU with EGL)" >&2; fi; }

render: $(DEPS) osmesa
	$(PY_RUN) -m hyperjax render --run '$(RUN)' $(call opt,DIR,--dir) $(call opt,OUT,--out) \
	  $(call opt,METHOD,--method) $(call opt,SEED_INDEX,--seed-index) $(call opt,STEPS,--steps) \
	  $(call opt,FRAME_EVERY,--frame-every) $(call opt,WIDTH,--width) $(ARGS)

evaluate: $(DEPS)
	$(PY_RUN) -m hyperjax evaluate --run $(RUN) $(call opt,DIR,--dir) $(call opt,METHOD,--method) \
	  $(call opt,SEED_INDEX,--seed-index) $(call opt,EPISODES,--episodes) $(call opt,JSON,--json) \
	  $(ARGS)

clean:
	rm -rf .pytest_cache build *.egg-info
