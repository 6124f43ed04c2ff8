import functools
import os
import subprocess
import sys

import pytest

# Tests run on the CPU. Cheap XLA backend optimisation roughly halves compile times (most of a
# test's cost here) and does not change what is computed. The code it makes runs ~4x slower,
# which costs more than it saves in a long training run: those programs are compiled at level 1
# (the ``long_run_jit`` fixture; ``long_run_options`` for programs built by ``runner.Compiler``).
# The whole suite at level 1 took 1832 s against 1339 s at 0
# (three workers, this project's 2-core CPU, 2026-12-18).
os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
_fast_compile = "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true"
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
  os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _fast_compile).strip()

# XLA's older elemental emitters instead of its CPU fusion emitters cut compile times again: the
# smoke preset's four programs compiled in 23.9 s instead of 45.4 s on MJX Ant and in 3.8 s
# instead of 6.4 s on the point task (this 2-core CPU, jax 0.10.2, experiments/compile_probe.py,
# 2026-12-14), and the whole suite in ~10 min instead of ~12.5. jaxlib 0.11.2 no longer has the
# option, and XLA aborts on an unknown flag: one short process tries it first, and the answer is
# passed on to the processes started from here. Tests marked ``fusion_emitters`` run in a
# process of their own without it (one for all such tests of a file): they assert that programs
# of different structure computing the same thing (training with and without staggered
# evaluation, the env step on a second stream or not) agree bitwise, which XLA's default
# emitters give and the older ones do not. (The host loop matches the single call to within a
# tolerance, with either emitters: 20.7 s with the older ones against 26.6 s, 2026-12-24.)
LEGACY_EMITTERS_FLAG = "--xla_cpu_use_fusion_emitters=false"
FUSION_EMITTERS_ENV = "HYPERJAX_TEST_FUSION_EMITTERS"   # "1" in such a test's own process
_LEGACY_KNOWN_ENV = "HYPERJAX_TEST_LEGACY_EMITTERS_KNOWN"
_flags = [f for f in os.environ["XLA_FLAGS"].split() if f != LEGACY_EMITTERS_FLAG]
if _LEGACY_KNOWN_ENV not in os.environ:
  _probe = subprocess.run(
      [sys.executable, "-c", "import jax.numpy as jnp; jnp.zeros(1).block_until_ready()"],
      env=dict(os.environ, XLA_FLAGS=" ".join(_flags + [LEGACY_EMITTERS_FLAG])),
      capture_output=True, timeout=120)
  os.environ[_LEGACY_KNOWN_ENV] = "1" if _probe.returncode == 0 else "0"
_legacy = (os.environ[_LEGACY_KNOWN_ENV] == "1" and os.environ.get(FUSION_EMITTERS_ENV) != "1")
os.environ["XLA_FLAGS"] = " ".join(_flags + [LEGACY_EMITTERS_FLAG] * _legacy)

# One persistent compilation cache for the whole test session, shared with the CLI subprocesses
# the tests start and with pytest-xdist's worker processes (they inherit the environment of the
# process that loaded this file first): each program compiles once. JAX falls back to compiling
# if it ever reads an entry another process is still writing. The process that made the folder
# removes it when it exits.
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
  import atexit
  import shutil
  import tempfile
  os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="hyperjax-jax-cache-")
  atexit.register(shutil.rmtree, os.environ["JAX_COMPILATION_CACHE_DIR"], True)
  os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
  os.environ["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"] = "0"


LONG_RUN_OPTIONS = {"xla_backend_optimization_level": 1}
# The same as XLA_FLAGS, for a CLI process that trains for long (the ``long_run`` runs of
# test_cli.py and test_resume.py): the suite's flags with LONG_RUN_OPTIONS' values in place.
LONG_RUN_XLA_FLAGS_ENV = "HYPERJAX_TEST_LONG_RUN_XLA_FLAGS"
os.environ[LONG_RUN_XLA_FLAGS_ENV] = " ".join(
    [f for f in os.environ["XLA_FLAGS"].split()
     if f.lstrip("-").split("=")[0] not in LONG_RUN_OPTIONS]
    + [f"--{name}={value}" for name, value in LONG_RUN_OPTIONS.items()])


@pytest.fixture(scope="session")
def long_run_options():
  """``long_run_jit``'s compiler options, for programs built by ``runner.Compiler``."""
  return dict(LONG_RUN_OPTIONS)


@pytest.fixture(scope="session")
def long_run_jit():
  """``jax.jit`` for a program that trains for long: XLA's backend optimisation level 1, not
  the suite's 0. The smoke preset on the point task at 44,800 env steps, compile and run, took
  22 s against 45 s (this project's 2-core CPU, 2026-12-18); below ~9,000 env steps 0 is
  faster. It computes in a different order: only for tests that compare nothing bitwise."""
  import jax
  return functools.partial(jax.jit, compiler_options=dict(LONG_RUN_OPTIONS))


def pytest_configure(config):
  config.addinivalue_line("markers", "fusion_emitters: runs in a process of its own with XLA's "
                          "default CPU emitters (see tests/conftest.py)")
  config.addinivalue_line("markers", "tools: runs an experiments/ tool (a GPU session's probe or "
                          "diagnostic) end to end on a tiny case; `make test-all` runs these, "
                          "`make test` (CI's) leaves them out (see the Makefile)")


_FUSION_REPORT_ENV = "HYPERJAX_TEST_FUSION_REPORT"   # where such a process writes its outcomes
_fusion_outcomes = {}   # nodeid -> (passed, what failed), from the fresh process


def _run_fusion_emitters_tests(item):
  """One fresh pytest process without the older emitters for this session's ``fusion_emitters``
  tests in ``item``'s file that have not run yet (each process costs ~3 s of start-up and
  collection before its first test); records each test's outcome in ``_fusion_outcomes``."""
  import json
  import tempfile
  nodeids = [i.nodeid for i in item.session.items if i.path == item.path
             and i.get_closest_marker("fusion_emitters") and i.nodeid not in _fusion_outcomes]
  with tempfile.TemporaryDirectory() as tmp:
    report = os.path.join(tmp, "outcomes.jsonl")
    env = dict(os.environ, XLA_FLAGS=" ".join(_flags),
               **{FUSION_EMITTERS_ENV: "1", _FUSION_REPORT_ENV: report})
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           *nodeids], cwd=str(item.config.rootpath), env=env,
                          capture_output=True, text=True)
    phases = {}
    if os.path.exists(report):
      with open(report) as f:
        for line in f:
          r = json.loads(line)
          phases.setdefault(r["nodeid"], []).append(r)
  output = f"{proc.stdout[-6000:]}{proc.stderr[-2000:]}"
  for nodeid in nodeids:
    got = phases.get(nodeid, [])
    failed = [r["longrepr"] for r in got if r["outcome"] == "failed"]
    if failed:
      _fusion_outcomes[nodeid] = (False, "\n".join(failed))
    elif not any(r["when"] == "call" for r in got):
      _fusion_outcomes[nodeid] = (False, f"no result (exit {proc.returncode}):\n{output}")
    else:
      _fusion_outcomes[nodeid] = (True, None)


@pytest.hookimpl(tryfirst=True)
def pytest_pyfunc_call(pyfuncitem):
  """A ``fusion_emitters`` test, where this process compiles with the older emitters: run it
  again in a fresh pytest process without them, and pass or fail with it. The first such test
  of a file runs all of them there in one process (``_run_fusion_emitters_tests``)."""
  if not (_legacy and pyfuncitem.get_closest_marker("fusion_emitters")):
    return None
  if pyfuncitem.nodeid not in _fusion_outcomes:
    _run_fusion_emitters_tests(pyfuncitem)
  passed, failure = _fusion_outcomes[pyfuncitem.nodeid]
  if not passed:
    pytest.fail(f"in its own process with XLA's fusion emitters:\n{failure}", pytrace=False)
  return True


def pytest_runtest_logreport(report):
  """In the fresh process of ``_run_fusion_emitters_tests``: each phase's outcome, for the
  process that started it."""
  path = os.environ.get(_FUSION_REPORT_ENV)
  if path and os.environ.get(FUSION_EMITTERS_ENV) == "1":
    import json
    with open(path, "a") as f:
      f.write(json.dumps(dict(nodeid=report.nodeid, when=report.when, outcome=report.outcome,
                              longrepr=str(report.longrepr) if report.failed else None)) + "\n")


# The files whose tests cost the most start first, so that none of them is left running alone at
# the end (pytest-xdist hands each worker whole files, in the collection's order: the Makefile
# turns off its default order, by the number of tests in a file). Per-file seconds of test time
# in one `make test` run on this project's 2-core CPU, 2026-12-17, three workers: train 1180,
# bench 970, cli 668, resume 395, hierarchy 288, transfer 253, ant 109 (the rest <100 each). By
# number of tests test_resume.py came 12th of 17: its eight tests ran alone for the last ~120 s.
HEAVIEST_FIRST = ("test_train.py", "test_bench.py", "test_cli.py", "test_resume.py",
                  "test_hierarchy.py", "test_transfer.py", "test_ant.py")


def pytest_collection_modifyitems(items):
  rank = {name: i for i, name in enumerate(HEAVIEST_FIRST)}
  items.sort(key=lambda item: rank.get(item.path.name, len(rank)))   # stable within a file
