"""The command line through a subprocess (``python -m hyperjax``): bad input ends in one line on
stderr and exit code 2 with nothing written; a fuzz of invalid options never shows a traceback;
pretrain, transfer, figures and ``make pretrain`` write the run directories they promise."""

import concurrent.futures
import csv
import dataclasses
import glob
import json
import os
import random
import re
import shutil
import contextlib
import io
import subprocess
import tarfile
import traceback
import sys
import time

import jax
import numpy as np
import pytest

from hyperjax import checkpoint, cli, runio
from hyperjax.config import Config
from hyperjax.runio import METRIC_COLUMNS

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
POINT = ("--preset", "smoke", "--env", "point")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def cli_env(long_run=False) -> dict:
  """The test process's env (conftest's JAX_PLATFORMS=cpu and fast-compile XLA_FLAGS) + the repo.
  ``long_run``: XLA's backend optimisation level 1 instead (conftest's ``long_run_options``), for
  the 2-seed smoke pretrain runs of ``workspace``, whose code then runs ~4x faster: a warm-cache
  run took 12.4 s of CPU against 17.0 s (this project's 2-core CPU, 2026-12-24)."""
  env = dict(os.environ)
  env["PYTHONPATH"] = os.pathsep.join(p for p in (REPO, env.get("PYTHONPATH")) if p)
  env["JAX_PLATFORMS"] = "cpu"
  assert "xla_backend_optimization_level" in env.get("XLA_FLAGS", "")
  if long_run:
    env["XLA_FLAGS"] = env["HYPERJAX_TEST_LONG_RUN_XLA_FLAGS"]   # set by tests/conftest.py
  return env


def run_cli(args, cwd, timeout=600, long_run=False) -> subprocess.CompletedProcess:
  return subprocess.run([sys.executable, "-m", "hyperjax", *map(str, args)], cwd=str(cwd),
                        env=cli_env(long_run), capture_output=True, text=True, timeout=timeout)


def assert_ok(proc):
  assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
  assert "Traceback" not in proc.stdout + proc.stderr


def snapshot(root) -> dict:
  """Every file under ``root`` with its size, mtime and content (to see that nothing changed)."""
  out = {}
  for dirpath, dirnames, filenames in os.walk(root):
    out[os.path.relpath(dirpath, root)] = sorted(dirnames)
    for name in filenames:
      path = os.path.join(dirpath, name)
      with open(path, "rb") as f:
        out[os.path.relpath(path, root)] = (os.stat(path).st_mtime_ns, f.read())
  return out


def read_rows(run_dir):
  with open(os.path.join(run_dir, "metrics.csv")) as f:
    reader = csv.DictReader(f)
    return reader.fieldnames, list(reader)


def assert_pretrain_run(run_dir, num_seeds, env_name):
  """config.json with every field, metrics.csv rows, TensorBoard events, a loadable llp/."""
  with open(os.path.join(run_dir, "config.json")) as f:
    meta = json.load(f)
  assert meta["kind"] == "pretrain"
  assert set(meta["config"]) == {f.name for f in dataclasses.fields(Config)}
  cfg = Config.from_dict(meta["config"])
  assert cfg.env == env_name and meta["seeds"] == list(range(num_seeds))
  assert set(meta["stopping"]) == {"time_limit_s", "target_return", "target_check"}

  header, rows = read_rows(run_dir)
  assert header == list(METRIC_COLUMNS)
  for column in ("seed", "env_steps", "eval_return", "eval_return_stderr", "wall_s"):
    assert column in header
  assert len(rows) == num_seeds * (cfg.num_chunks + 1)
  for seed in range(num_seeds):
    steps = [int(r["env_steps"]) for r in rows if int(r["seed"]) == seed]
    assert len(steps) == cfg.num_chunks + 1 and steps == sorted(steps)
    assert steps[-1] == cfg.total_steps
  assert all(np.isfinite(float(r["eval_return"])) for r in rows)

  events = glob.glob(os.path.join(run_dir, "tb", "events.out.tfevents.*"))
  assert events and all(os.path.getsize(e) > 0 for e in events)

  llp_cfg, frozen = checkpoint.load_llp(run_dir)
  assert llp_cfg == cfg
  leaves = jax.tree.leaves(frozen["actor"])
  assert leaves and all(x.shape[0] == num_seeds for x in leaves)
  assert all(x.shape[0] == num_seeds for x in jax.tree.leaves(frozen["obs_stats"]))
  if num_seeds > 1:   # seeds are separate runs, not copies
    assert any(not np.allclose(x[0], x[1]) for x in leaves)


def assert_progress_lines_match_metrics(output, run_dir, episode_length):
  """Each chunk's progress line and the final line report metrics.csv's mean eval return and
  mean eval episode length (over seeds) at that eval point."""
  _, rows = read_rows(run_dir)
  by_step = {}
  for r in rows:
    by_step.setdefault(int(r["env_steps"]), []).append(r)
  mean = lambda step, col: float(np.mean([float(r[col]) for r in by_step[step]]))
  chunk = re.findall(r"chunk \d+/\d+ .* eval return \(at ([\d.]+)(k|M)\) (-?[\d.]+) \(min .*\), "
                     r"episode length (\d+)/(\d+)  ETA", output)
  steps = sorted(by_step)
  assert len(chunk) == len(steps) - 1, output
  for (value, unit, ret, length, cap), step in zip(chunk, steps[:-1]):
    assert float(value) * (1e3 if unit == "k" else 1e6) == pytest.approx(step, rel=2e-3)
    assert float(ret) == pytest.approx(mean(step, "eval_return"), abs=0.051)
    assert int(length) == round(mean(step, "eval_length")) and int(cap) == episode_length
  done = re.search(r"final eval return (-?[\d.]+) \(min .*\), episode length (\d+)/(\d+)", output)
  assert done, output
  assert float(done.group(1)) == pytest.approx(mean(steps[-1], "eval_return"), abs=0.051)
  assert int(done.group(2)) == round(mean(steps[-1], "eval_length"))


# Happy paths (they compile and train) ------------------------------------------------------------

@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
  """A folder with ``runs/p``: a 2-seed smoke pretrain of the point mass (the LLP of the tests)."""
  root = tmp_path_factory.mktemp("workspace")
  proc = run_cli(["pretrain", *POINT, "--seeds", 2, "--out", "runs/p", "--compile-cache",
                  root.parent / f"{root.name}-xla-cache"], cwd=root, long_run=True)
  assert_ok(proc)
  (root / "pretrain.out").write_text(proc.stdout + proc.stderr)
  return root


def test_pretrain_writes_the_run_directory(workspace):
  assert sorted(os.listdir(workspace / "runs")) == ["p"]
  assert {"config.json", "metrics.csv", "tb", "llp"} <= set(os.listdir(workspace / "runs" / "p"))
  assert_pretrain_run(str(workspace / "runs" / "p"), num_seeds=2, env_name="point")
  assert_progress_lines_match_metrics((workspace / "pretrain.out").read_text(),
                                      workspace / "runs" / "p", episode_length=100)


def test_compile_cache_is_filled_and_a_cached_run_gives_the_same_rows(workspace, tmp_path):
  cache = workspace.parent / f"{workspace.name}-xla-cache"
  entries = os.listdir(cache)
  assert entries, "the first run left no compiled programs in --compile-cache"
  proc = run_cli(["pretrain", *POINT, "--seeds", 2, "--out", tmp_path / "again",
                  "--compile-cache", cache], cwd=tmp_path, long_run=True)
  assert_ok(proc)
  drop_wall = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
  assert drop_wall(read_rows(tmp_path / "again")[1]) == drop_wall(
      read_rows(workspace / "runs" / "p")[1])
  assert sorted(os.listdir(cache)) == sorted(entries)   # nothing new to compile: all cached


def test_trace_cache_lets_the_next_process_skip_tracing_with_the_same_rows(tmp_path):
  """Two processes with one --trace-cache (a folder not yet there): the first exports its four
  programs, the second loads all four and writes the same rows (what a key must hold to be the
  same in another process: tests/test_train.py asserts it is of the init's inputs alone)."""
  rows = []
  for name in ("first", "second"):
    proc = run_cli(["pretrain", *POINT, "--steps", 6400, "--out", tmp_path / name, "--trace-cache",
                    tmp_path / "cache" / "traces"], cwd=tmp_path)
    assert_ok(proc)
    loaded = "(init, warmup, chunk, evaluate loaded from the trace cache, not traced)"
    assert (loaded in proc.stdout) == (name == "second"), proc.stdout
    rows.append([{k: v for k, v in r.items() if k != "wall_s"}
                 for r in read_rows(tmp_path / name)[1]])
  assert rows[0] == rows[1] and len(os.listdir(tmp_path / "cache" / "traces")) == 4


def test_compile_cache_default_is_the_user_cache_unless_a_setting_names_one(tmp_path):
  """The flag, then $HYPERJAX_COMPILE_CACHE, then JAX's own $JAX_COMPILATION_CACHE_DIR (left to
  JAX), then $XDG_CACHE_HOME/hyperjax/jax, then ~/.cache/hyperjax/jax; 'off' stays 'off'."""
  from hyperjax.cli import compile_cache_dir
  home = os.path.expanduser("~")
  assert compile_cache_dir(None, {}) == os.path.join(home, ".cache", "hyperjax", "jax")
  assert compile_cache_dir(None, {"XDG_CACHE_HOME": str(tmp_path)}) == str(
      tmp_path / "hyperjax" / "jax")
  assert compile_cache_dir(None, {"JAX_COMPILATION_CACHE_DIR": "/j",
                                  "XDG_CACHE_HOME": str(tmp_path)}) is None
  assert compile_cache_dir(None, {"HYPERJAX_COMPILE_CACHE": "/h",
                                  "JAX_COMPILATION_CACHE_DIR": "/j"}) == "/h"
  assert compile_cache_dir("off", {"HYPERJAX_COMPILE_CACHE": "/h"}) == "off"
  assert compile_cache_dir("/d", {"HYPERJAX_COMPILE_CACHE": "/h"}) == "/d"


def _cache_env(tmp):
  """cli_env() with no compilation cache named, user caches under ``tmp``/xdg."""
  env = {k: v for k, v in cli_env().items()
         if k not in ("JAX_COMPILATION_CACHE_DIR", "HYPERJAX_COMPILE_CACHE")}
  env.update(XDG_CACHE_HOME=str(tmp / "xdg"), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
  return env


@pytest.fixture(scope="module")
def cache_off_run(tmp_path_factory):
  """One cold run for two tests: ``pretrain --compile-cache off --deterministic`` (point task,
  6,400 env steps) in an empty folder, with JAX's own $JAX_COMPILATION_CACHE_DIR set to
  ``jax-own`` there and no other cache named. Each option alone compiles every program anew (the
  deterministic-ops flag is part of the cache key), so one run serves both: ``(proc, folder,
  XLA_FLAGS before)``."""
  tmp = tmp_path_factory.mktemp("cache_off")
  env = dict(_cache_env(tmp), JAX_COMPILATION_CACHE_DIR=str(tmp / "jax-own"))
  proc = subprocess.run([sys.executable, "-m", "hyperjax", "pretrain", *POINT, "--steps", "6400",
                         "--out", "r", "--quiet", "--compile-cache", "off", "--deterministic"],
                        cwd=str(tmp), env=env, capture_output=True, text=True, timeout=600)
  return proc, tmp, env.get("XLA_FLAGS", "")


def test_compile_cache_is_on_by_default_in_the_user_cache_and_off_writes_none(tmp_path,
                                                                              cache_off_run):
  """With no setting, a run fills $XDG_CACHE_HOME/hyperjax/jax; with --compile-cache off and
  JAX's own $JAX_COMPILATION_CACHE_DIR set, nothing is written there."""
  env = _cache_env(tmp_path)
  args = [sys.executable, "-m", "hyperjax", "pretrain", *POINT, "--steps", "6400"]
  proc = subprocess.run(args + ["--out", str(tmp_path / "a")], env=env, capture_output=True,
                        text=True, timeout=300)
  assert_ok(proc)
  assert os.listdir(tmp_path / "xdg" / "hyperjax" / "jax")
  proc, off, _ = cache_off_run
  assert_ok(proc)
  assert os.path.isdir(off / "r" / "llp")   # it ran to the end
  assert not os.path.exists(off / "jax-own") or not os.listdir(off / "jax-own")


def test_target_return_stops_the_run_after_the_chunk_that_reached_it(workspace, tmp_path):
  """--target-return -1000 is reached by the first evaluation: the run stops after chunk 1, its
  rows are the full run's first rows, and the final evaluation is at chunk 1's end."""
  cache = workspace.parent / f"{workspace.name}-xla-cache"
  proc = run_cli(["pretrain", *POINT, "--seeds", 2, "--out", tmp_path / "t", "--compile-cache",
                  cache, "--target-return", "-1000"], cwd=tmp_path, long_run=True)
  assert_ok(proc)
  assert re.search(r"\[pretrain\] target return -1000 reached: mean eval return -?[\d.]+ at "
                   r"3\.2k env steps, known after [\d.]+s; stopping at 6\.4k env steps", proc.stdout)
  drop_wall = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
  rows, full = read_rows(tmp_path / "t")[1], read_rows(workspace / "runs" / "p")[1]
  assert [int(r["env_steps"]) for r in rows] == [3200, 3200, 6400, 6400]
  assert drop_wall(rows[:2]) == drop_wall(full[:2])
  assert os.path.isdir(tmp_path / "t" / "llp")
  stopping = json.loads((tmp_path / "t" / "config.json").read_text())["stopping"]
  assert stopping == {"time_limit_s": None, "target_return": -1000.0, "target_check": None}


def test_deterministic_adds_xlas_flag_and_keeps_the_users_flags(cache_off_run):
  """--deterministic puts XLA's deterministic-ops flag into XLA_FLAGS before JAX starts (the
  run's config.json records the flags it ran with), next to the flags already set."""
  proc, tmp_path, before = cache_off_run
  assert_ok(proc)
  flags = json.loads((tmp_path / "r" / "config.json").read_text())["environment"]["xla_flags"]
  # in-process CLI runs of other tests may have added the fast-compile flag to this process's env
  fast = [] if cli.FAST_COMPILE_XLA_FLAG in before.split() else [cli.FAST_COMPILE_XLA_FLAG]
  assert flags.split() == before.split() + fast + [cli.DETERMINISTIC_XLA_FLAG]


@pytest.mark.parametrize("before, after", [
    ("", [cli.FAST_COMPILE_XLA_FLAG]),
    ("--xla_dump_to=/tmp/d", ["--xla_dump_to=/tmp/d", cli.FAST_COMPILE_XLA_FLAG]),
    ("--xla_gpu_enable_triton_gemm=true", ["--xla_gpu_enable_triton_gemm=true"]),   # the user's wins
    ("--xla_gpu_enable_triton_gemm", ["--xla_gpu_enable_triton_gemm"]),
    # a longer flag that merely starts with the same name is another option: not the user's setting
    ("--xla_gpu_enable_triton_gemm_any=true",
     ["--xla_gpu_enable_triton_gemm_any=true", cli.FAST_COMPILE_XLA_FLAG]),
])
def test_default_xla_flags_add_the_fast_compile_flag_unless_the_user_set_it(monkeypatch, before,
                                                                             after):
  monkeypatch.setenv("XLA_FLAGS", before)
  cli.use_default_xla_flags()
  assert os.environ["XLA_FLAGS"].split() == after
  cli.use_default_xla_flags()   # idempotent
  assert os.environ["XLA_FLAGS"].split() == after


@pytest.fixture(scope="module")
def transfer_run(workspace):
  """``transfer --dir -x`` with no --llp: it must take the newest pretrain run (runs/p, newer than
  an older copy of it)."""
  runs = workspace / "runs"
  shutil.copytree(runs / "p", runs / "older")
  past = time.time() - 3600
  os.utime(runs / "older" / "config.json", (past, past))
  before = set(os.listdir(runs))
  proc = run_cli(["transfer", "--dir", "-x", "--method", "hlp,finetune,zeroshot", "--preset",
                  "smoke", "--seeds", 1], cwd=workspace)
  assert_ok(proc)
  new = sorted(set(os.listdir(runs)) - before)
  assert len(new) == 1 and new[0].startswith("transfer-"), new
  return runs / new[0]


def test_transfer_seed_s_starts_from_llp_seed_s_mod_the_llp_seeds(workspace, tmp_path):
  """`--seed 1 --seeds 1` over the 2-seed LLP runs/p is the second run of `--seeds 2`: the same
  LLP seed (1), so the same zero-shot evaluation."""
  returns = {}
  for name, opts in (("both", ["--seeds", 2]), ("second", ["--seeds", 1, "--seed", 1])):
    proc = run_cli(["transfer", "--dir", "-x", "--method", "zeroshot", "--preset", "smoke",
                    "--llp", workspace / "runs" / "p", "--out", tmp_path / name, *opts],
                   cwd=tmp_path)
    assert_ok(proc)
    returns[name] = {int(r["seed"]): float(r["eval_return"]) for r in read_rows(tmp_path / name)[1]}
  assert sorted(returns["both"]) == [0, 1] and sorted(returns["second"]) == [1]
  assert returns["both"][0] != returns["both"][1]   # the two LLP seeds differ
  assert returns["second"][1] == pytest.approx(returns["both"][1], rel=1e-5)


def test_transfer_takes_the_newest_llp_and_writes_metrics_and_params(workspace, transfer_run):
  with open(transfer_run / "config.json") as f:
    meta = json.load(f)
  assert meta["kind"] == "transfer"
  assert meta["llp"] == os.path.abspath(workspace / "runs" / "p")
  assert meta["methods"] == ["hlp", "finetune", "zeroshot"] and meta["directions"] == ["-x"]
  assert meta["config"]["env"] == "point"   # inherited from the LLP
  assert meta["stopping"] == {"time_limit_s": None, "target_return": None, "target_check": None}
  header, rows = read_rows(transfer_run)
  assert "method" in header and "direction" in header
  assert {r["method"] for r in rows} == {"hlp", "finetune", "zeroshot"}
  assert {r["direction"] for r in rows} == {"-x"}
  for method in ("hlp", "finetune"):
    assert os.path.isdir(transfer_run / method)
    params = checkpoint.load_tree(str(transfer_run / method))
    assert all(x.shape[0] == 1 for x in jax.tree.leaves(params))
  assert not os.path.exists(transfer_run / "zeroshot")   # evaluated only, nothing trained


def test_transfer_takes_an_archived_llp_and_keeps_it_in_its_run(workspace, transfer_run, tmp_path):
  """`--llp RUN.tgz` (a pretrain run packed as the GPU sessions' docs/*/pre.tgz are): the run is
  unpacked into the transfer's run directory as llp_run/, config.json names it and the archive,
  its zero-shot rows are those of the same LLP given as a folder, and a run moved elsewhere still
  finds its LLP (resume and render look there); nothing is left in the temporary folder."""
  archive = tmp_path / "p.tgz"
  with tarfile.open(archive, "w:gz") as tar:
    tar.add(workspace / "runs" / "p", arcname="runs/p")
  out = tmp_path / "tr"
  tmp = tmp_path / "tmp"
  tmp.mkdir()
  proc = subprocess.run([sys.executable, "-m", "hyperjax", "transfer", "--dir", "-x", "--method",
                         "zeroshot", "--preset", "smoke", "--llp", str(archive), "--out", str(out)],
                        cwd=str(tmp_path), env=dict(cli_env(), TMPDIR=str(tmp)),
                        capture_output=True, text=True, timeout=600)
  assert_ok(proc)
  assert f"LLP {out / 'llp_run'} (unpacked from {archive})" in proc.stdout
  meta = json.loads((out / "config.json").read_text())
  assert meta["llp"] == str(out / "llp_run") and meta["llp_archive"] == str(archive)
  assert {"config.json", "metrics.csv", "llp"} <= set(os.listdir(out / "llp_run"))
  assert os.listdir(tmp) == []
  drop_wall = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
  assert drop_wall(read_rows(out)[1]) == drop_wall(
      [r for r in read_rows(transfer_run)[1] if r["method"] == "zeroshot"])
  moved = tmp_path / "elsewhere" / "tr"
  shutil.move(str(out), str(moved))
  assert runio.find_llp(str(moved), meta["llp"]) == str(moved / "llp_run")
  shutil.rmtree(moved / "llp_run")
  with pytest.raises(ValueError, match="the LLP of .* is gone: it is neither at .* nor at "
                     ".*llp_run"):
    runio.find_llp(str(moved), meta["llp"])


def test_anchor_weights_train_in_one_program_and_weight_0_is_the_paper_method(
    workspace, transfer_run, tmp_path):
  """`--actor-anchor 0,1`: each method trains both weights in one program. Its weight-0 runs are
  transfer_run's plain hlp and finetune (the same LLP, seed and direction), row for row, to float
  rounding (a program of twice the batch reduces in another order, and RL grows that); the
  weight-1 runs are labelled apart and differ; params are saved per label, as render reads
  them. zeroshot, listed with them, runs once without a weight, as in transfer_run."""
  from hyperjax import render
  out = tmp_path / "anchors"
  proc = run_cli(["transfer", "--dir", "-x", "--method", "hlp,finetune,zeroshot", "--preset",
                  "smoke", "--llp", workspace / "runs" / "p", "--actor-anchor", "0,1", "--out",
                  out], cwd=tmp_path)
  assert_ok(proc)
  assert "actor anchor weights 0, 1" in proc.stdout
  assert "[hlp] 2 run(s) in one program" in proc.stdout
  assert "--actor-anchor applies to hlp and finetune: zeroshot runs without it" in proc.stdout
  meta = json.loads((out / "config.json").read_text())
  assert meta["anchors"] == [0.0, 1.0] and meta["configs"]["hlp"]["actor_anchor"] == 1.0
  assert meta["configs"]["zeroshot"]["actor_anchor"] == 0.0
  key = lambda r: (r["method"], r["direction"], r["seed"], r["env_steps"])
  before = {key(r): r for r in read_rows(transfer_run)[1]}
  rows = {key(r): r for r in read_rows(out)[1]}
  zeroshot = [k for k in rows if k[0] == "zeroshot"]
  assert zeroshot == [k for k in before if k[0] == "zeroshot"]
  assert [rows[k]["eval_return"] for k in zeroshot] == [before[k]["eval_return"] for k in zeroshot]
  plain = {k: r for k, r in before.items() if k[0] != "zeroshot"}
  assert {k[0] for k in rows} == {"hlp", "hlp-anchor1", "finetune", "finetune-anchor1", "zeroshot"}
  columns = ("eval_return", "eval_length", "critic_loss", "actor_loss", "q", "train_reward")
  values = lambda r: [float(r[c]) if r[c] else np.nan for c in columns]   # "": not measured yet
  for k, r in plain.items():
    assert values(rows[k]) == pytest.approx(values(r), rel=1e-2, nan_ok=True), k
  for method in ("hlp", "finetune"):
    anchored = [rows[(f"{method}-anchor1",) + k[1:]]["actor_loss"] for k in plain if k[0] == method]
    assert anchored != [plain[k]["actor_loss"] for k in plain if k[0] == method]
    for label in (method, f"{method}-anchor1"):
      params = checkpoint.load_tree(str(out / label))
      assert all(x.shape[0] == 1 for x in jax.tree.leaves(params)), label
      spec = render.load_run_policy(str(out), method=label)
      assert spec.method == label and spec.cfg.actor_anchor == (1.0 if "anchor" in label else 0.0)
      jax.tree.map(np.testing.assert_array_equal, spec.params, jax.tree.map(lambda x: x[0], params))


def test_figures_writes_pngs_and_results_table(workspace, transfer_run):
  proc = run_cli(["figures"], cwd=workspace)
  assert_ok(proc)
  out = workspace / "runs" / "figures"
  for name in ("figure2_pretrain.png", "figure3_transfer.png"):
    with open(out / name, "rb") as f:
      assert f.read(8) == PNG_MAGIC, name
  text = (out / "results.md").read_text()
  assert "hlp" in text and "-x" in text
  # One seed a method: the difference from fine-tuning has no interval, so no verdict.
  assert "| -x | hlp | finetune | 1 / 1 |" in text and "[n/a]" in text and "| n/a / n/a |" in text
  with open(out / "differences.csv") as f:
    assert [(r["direction"], r["method"], r["baseline"]) for r in csv.DictReader(f)] == [
        ("-x", "hlp", "finetune")]


@pytest.mark.parametrize("target, mark", [("test", "not tools"), ("test-all", None)])
def test_make_test_leaves_out_the_tools_tests_and_test_all_runs_them(target, mark):
  """`make test` (CI's command) deselects the `tools` tests; `make test-all` runs every test (a
  dry run: nothing runs)."""
  proc = subprocess.run(["make", "-n", target, "PY_RUN=python3"], cwd=REPO, capture_output=True,
                        text=True, timeout=60)
  assert proc.returncode == 0, proc.stderr
  (line,) = [x for x in proc.stdout.splitlines() if " -m pytest " in x]
  assert (f'-m "{mark}"' in line) == (mark is not None) and line.endswith(" tests"), line
  if mark is None:
    assert " -m " not in line.split(" -m pytest ", 1)[1], line


@pytest.mark.parametrize("target", ["pretrain", "transfer", "transfer-all"])
def test_make_variables_become_cli_options(target):
  """The Make variables of README's list reach the command line (a dry run: nothing runs)."""
  proc = subprocess.run(["make", "-n", target, "DIR=-x", "PRESET=fast", "SEEDS=3", "STEPS=99",
                         "TIME_LIMIT=120", "TARGET=6000", "TARGET_CHECK=1000", "CKPT_EVERY=0",
                         "DETERMINISTIC=1", "FINAL_EPISODES=256", "QUIET=1", "ANCHOR=0,0.4",
                         "TRACE_CACHE=tc", "PY_RUN=python3"], cwd=REPO,
                        capture_output=True, text=True,
                        timeout=60)
  assert proc.returncode == 0, proc.stderr
  words = proc.stdout.split()
  pairs = {(words[i], words[i + 1]) for i in range(len(words) - 1)}
  assert {("--preset", "fast"), ("--seeds", "3"), ("--steps", "99"), ("--time-limit", "120"),
          ("--target-return", "6000"), ("--target-check", "1000"), ("--ckpt-every", "0"),
          ("--final-eval-envs", "256")} <= pairs
  assert "--deterministic" in words and "--quiet" in words
  assert (("--dir", "'-x'") in pairs) == (target == "transfer")
  assert (("--actor-anchor", "0,0.4") in pairs) == target.startswith("transfer")
  assert (("--trace-cache", "tc") in pairs) == (target == "pretrain")


def test_make_pretrain_on_ant(tmp_path):
  """The slow one: ``make pretrain`` on the default env (MJX Ant compiled on the CPU)."""
  out = tmp_path / "ant"
  t0 = time.perf_counter()
  proc = subprocess.run(["make", "pretrain", "PRESET=smoke", f"OUT={out}", "CKPT_EVERY=1",
                         f"PY_RUN={sys.executable}"], cwd=REPO, env=cli_env(),
                        capture_output=True, text=True, timeout=900)
  wall = time.perf_counter() - t0
  print(f"make pretrain PRESET=smoke (ant): {wall:.1f}s")
  assert_ok(proc)
  assert_pretrain_run(str(out), num_seeds=1, env_name="ant")
  assert_progress_lines_match_metrics(proc.stdout + proc.stderr, out, episode_length=100)
  # The whole Ant training state (MJX data has zero-size arrays) checkpoints and reads back.
  from hyperjax import checkpoint
  latest = checkpoint.latest_state(str(out / "ckpt"))
  assert latest is not None and latest.endswith("chunk-000002"), os.listdir(out / "ckpt")
  assert len(checkpoint.load_tree(os.path.join(latest, "state"))) > 10


# Bad input: exit 2, one line, nothing written ---------------------------------------------------

def _bad_cases():
  """(id, argv) where {llp}, {notrun}, {corrupt}, {antcfg}, {existing} are prepared folders."""
  llp = ("--llp", "{llp}")
  transfer_x = ("transfer", "--dir", "+x", "--preset", "smoke", *llp)   # then the bad option
  cases = [
      ("steps-0", ["pretrain", *POINT, "--steps", "0"]),
      ("steps-neg", ["pretrain", *POINT, "--steps", "-5"]),
      ("num-envs-0", ["pretrain", *POINT, "--num-envs", "0"]),
      ("batch-gt-buffer", ["pretrain", *POINT, "--batch-size", "4096", "--buffer-size", "2048"]),
      ("gamma-1", ["pretrain", *POINT, "--gamma", "1.0"]),
      ("critic-atoms-1", ["pretrain", *POINT, "--critic-atoms", "1"]),
      ("critic-v-range", ["pretrain", *POINT, "--critic-atoms", "51", "--critic-v-min", "10",
                          "--critic-v-max", "10"]),
      ("gamma-0", ["pretrain", *POINT, "--gamma", "0"]),
      ("tau-0", ["pretrain", *POINT, "--tau", "0"]),
      ("time-limit-0", ["pretrain", *POINT, "--time-limit", "0"]),
      ("target-return-nan", ["pretrain", *POINT, "--target-return", "nan"]),
      ("transfer-target-return-inf", ["transfer", "--dir", "+x", *llp, "--preset", "smoke",
                                      "--target-return", "inf"]),
      ("target-check-alone", ["pretrain", *POINT, "--target-check", "100"]),
      ("final-eval-envs-neg", ["pretrain", *POINT, "--final-eval-envs", "-1"]),
      ("target-check-negative", ["pretrain", *POINT, "--target-return", "50", "--target-check",
                                 "-1"]),
      ("tau-1.5", ["pretrain", *POINT, "--tau", "1.5"]),
      ("preset-nope", ["pretrain", "--preset", "nope", "--env", "point"]),
      ("env-nope", ["pretrain", "--preset", "smoke", "--env", "nope"]),
      ("direction-+z", ["pretrain", *POINT, "--direction", "+z"]),
      ("direction-north", ["pretrain", *POINT, "--direction", "north"]),
      ("direction-empty", ["pretrain", *POINT, "--direction", ""]),
      ("direction-nan", ["pretrain", *POINT, "--direction", "nan"]),
      ("seed-overflow", ["pretrain", *POINT, "--seed", "1e19"]),
      ("seeds-0", ["pretrain", *POINT, "--seeds", "0"]),
      ("seeds-1e20", ["pretrain", *POINT, "--seeds", "1e20"]),
      ("transfer-seeds-1e20", [*transfer_x, "--seeds", "1e20"]),
      ("transfer-method-twice", [*transfer_x, "--method", "hlp,finetune,hlp"]),
      ("transfer-dir-twice", ["transfer", "--dir", "-x,+y,180", "--preset", "smoke", *llp]),
      ("transfer-angle-twice", ["transfer", "--dir", "40,+y,400", "--preset", "smoke", *llp]),
      ("transfer-label-twice", ["transfer", "--dir", "40,+y,40", "--preset", "smoke", *llp]),
      ("unknown-option", ["pretrain", *POINT, "--no-such-option", "1"]),
      ("bad-int", ["pretrain", *POINT, "--num-envs", "many"]),
      ("no-command", []),
      ("pretrain-out-exists", ["pretrain", *POINT, "--out", "{existing}"]),
      ("pretrain-bad-with-force", ["pretrain", *POINT, "--gamma", "1.0", "--out", "{existing}",
                                   "--force"]),
      ("transfer-dir-+z", ["transfer", "--dir", "+z", *llp]),
      ("transfer-dir-nan", ["transfer", "--dir", "nan", *llp]),
      ("transfer-dir-empty", ["transfer", "--dir", "", *llp]),
      ("transfer-no-dir", ["transfer", *llp]),
      ("transfer-method-nope", ["transfer", "--dir", "-x", "--method", "nope", *llp]),
      ("transfer-modulation-nope", ["transfer", "--dir", "+x", "--modulation", "nope",
                                    "--preset", "smoke", *llp]),
      ("transfer-llp-missing", ["transfer", "--dir", "+x", "--preset", "smoke", "--llp",
                                "{notrun}/missing"]),
      ("transfer-llp-not-a-run", ["transfer", "--dir", "+x", "--preset", "smoke", "--llp",
                                  "{notrun}"]),
      ("transfer-llp-corrupt", ["transfer", "--dir", "+x", "--preset", "smoke", "--llp",
                                "{corrupt}"]),
      ("transfer-llp-a-file", [*transfer_x[:-1], "{notrun}/notes.txt"]),
      ("transfer-llp-not-a-tar", [*transfer_x[:-1], "{archives}/notes.tgz"]),
      ("transfer-llp-archive-truncated", [*transfer_x[:-1], "{archives}/truncated.tgz"]),
      ("transfer-llp-archive-no-run", [*transfer_x[:-1], "{archives}/notes-only.tar.gz"]),
      ("transfer-llp-archive-two-runs", [*transfer_x[:-1], "{archives}/two-runs.tgz"]),
      ("transfer-llp-archive-unsafe", [*transfer_x[:-1], "{archives}/escape.tar"]),
      ("transfer-no-runs", ["transfer", "--dir", "+x", "--preset", "smoke"]),
      ("transfer-out-exists", [*transfer_x, "--out", "{existing}"]),
      ("transfer-env-clash", ["transfer", "--dir", "+x", "--preset", "smoke", "--env", "ant",
                              *llp]),
      ("transfer-obs-size", ["transfer", "--dir", "+x", "--preset", "smoke", "--llp",
                             "{antcfg}"]),
      ("transfer-seed-overflow", ["transfer", "--dir", "+x", "--preset", "smoke", "--seed",
                                  "1e19", *llp]),
      ("transfer-unknown-option", ["transfer", "--dir", "+x", "--bogus"]),
      ("compile-cache-is-a-file", ["pretrain", *POINT, "--compile-cache", "{existing}/keep.txt"]),
      ("compile-cache-under-a-file", ["pretrain", *POINT, "--compile-cache",
                                      "{existing}/keep.txt/cache"]),
      ("trace-cache-is-a-file", ["pretrain", *POINT, "--trace-cache", "{existing}/keep.txt"]),
      ("trace-cache-under-a-file", ["pretrain", *POINT, "--trace-cache",
                                    "{existing}/keep.txt/traces"]),
      # An output path through a file: refused before anything runs, with the path named.
      ("pretrain-out-under-a-file", ["pretrain", *POINT, "--out", "{existing}/keep.txt/run"]),
      ("transfer-out-under-a-file", [*transfer_x, "--out", "{existing}/keep.txt/run"]),
      ("figures-out-under-a-file", ["figures", "--runs", "{llp}", "--out",
                                    "{existing}/keep.txt/figs"]),
      ("render-out-under-a-file", ["render", "--run", "{llp}", "--out",
                                   "{existing}/keep.txt/video"]),
      ("render-run-empty", ["render", "--run", ""]),
      ("cpu-preset", ["pretrain", "--steps", "1"]),   # no --preset: the CPU preset, then invalid
      ("pretrain-actor-anchor", ["pretrain", *POINT, "--actor-anchor", "2.5"]),
      ("transfer-anchor-mixture", [*transfer_x, "--method", "mixture", "--actor-anchor", "1"]),
      ("transfer-anchor-untrained", [*transfer_x, "--method", "scratch,zeroshot",
                                     "--actor-anchor", "0,0.4"]),
      ("transfer-anchor-not-a-number", [*transfer_x, "--actor-anchor", "0.4,x"]),
      ("transfer-anchor-twice", [*transfer_x, "--actor-anchor", "1,0.4,1"]),
      ("transfer-anchor-same-label", [*transfer_x, "--actor-anchor", "0.1,0.1000001"]),
      ("transfer-anchor-zero-twice", [*transfer_x, "--actor-anchor", "0,-0"]),
      ("transfer-anchor-negative", [*transfer_x, "--actor-anchor", "0,-1"]),
      ("transfer-critic-warmup-too-long", [*transfer_x, "--critic-warmup-steps", "1000000"]),
  ]
  return cases


BAD_CASES = _bad_cases()
EXPECTED_IN_MESSAGE = {
    "transfer-no-runs": "run `make pretrain` first",
    "pretrain-out-exists": "already exists",
    "transfer-out-exists": "already exists",
    "transfer-llp-corrupt": "cannot be read",
    "seeds-1e20": "--seeds 100000000000000000000 is more than one program can hold (at most 65536",
    "transfer-seeds-1e20": "--seeds 100000000000000000000 is more than one program can hold",
    "render-run-empty": "--run is empty: name a pretrain or transfer run directory (make render",
    "transfer-method-twice": "--method 'hlp,finetune,hlp' names hlp twice",
    "transfer-dir-twice": "--dir '-x,+y,180' names one direction twice: 180 is -x",
    "transfer-label-twice": "--dir '40,+y,40' names 40 twice",
    "transfer-angle-twice": "--dir '40,+y,400' names one direction twice: 400 is 40",
    "transfer-llp-a-file": "notes.txt is a file: pass a pretrain run directory or an archive",
    "transfer-llp-not-a-tar": "notes.tgz cannot be read as a tar archive",
    "transfer-llp-archive-truncated": "truncated.tgz cannot be read as a tar archive",
    "transfer-llp-archive-no-run": "notes-only.tar.gz holds no pretrain run (a folder with",
    "transfer-llp-archive-two-runs": "holds 2 pretrain runs (a folder with config.json and llp/): "
                                     "runs/a, runs/b; unpack it and pass one",
    "transfer-llp-archive-unsafe": "refusing to unpack '../escape.txt'",
    "transfer-obs-size": "dim observations",
    "transfer-env-clash": "must match the LLP",
    "transfer-seed-overflow": "64-bit",
    "seed-overflow": "64-bit",
    "unknown-option": "unrecognized arguments",
    "batch-gt-buffer": "larger than the buffer",
    "compile-cache-is-a-file": "is not a directory",
    "compile-cache-under-a-file": "keep.txt is not a writable folder",
    "trace-cache-is-a-file": "exists and is not a directory",
    "trace-cache-under-a-file": "keep.txt is not a writable folder",
    "pretrain-out-under-a-file": "cannot create output directory",
    "transfer-out-under-a-file": "cannot create output directory",
    "figures-out-under-a-file": "cannot create output folder",
    "render-out-under-a-file": "cannot create output folder",
    "time-limit-0": "--time-limit must be a positive number of seconds, got 0.0",
    "target-return-nan": "--target-return must be a finite number, got nan",
    "transfer-target-return-inf": "--target-return must be a finite number, got inf",
    "target-check-alone": "--target-check needs --target-return",
    "final-eval-envs-neg": "final_eval_envs must be between 0 and 65536, got -1",
    "target-check-negative": "--target-check must be a finite number >= 0, got -1.0",
    "pretrain-actor-anchor": "pretraining has no LLP",
    "transfer-anchor-mixture": "hlp and finetune, not mixture",
    "transfer-anchor-untrained": "applies to the methods hlp and finetune, not scratch, zeroshot",
    "transfer-critic-warmup-too-long": "leaves the actor no step to learn in",
    "transfer-anchor-not-a-number": "expected weights >= 0, comma-separated, got '0.4,x'",
    "transfer-anchor-twice": "anchor weight 1 is listed twice in '1,0.4,1'",
    "transfer-anchor-same-label": "anchor weight 0.1 is listed twice in '0.1,0.1000001'",
    "transfer-anchor-zero-twice": "anchor weight 0 is listed twice in '0,-0'",
    "transfer-anchor-negative": "anchor weights must be finite and >= 0, got '-1'",
}


# These also run as real subprocesses: the whole program, stderr and exit code as a user sees them.
SUBPROCESS_CASES = ("unknown-option", "seed-overflow", "cpu-preset", "steps-0")


@pytest.fixture(scope="module")
def bad_results(workspace, tmp_path_factory):
  """Runs every bad case in its own empty cwd, two at a time (start-up is most of the cost);
  returns ``{id: (proc, cwd, snapshots before, snapshots after)}``."""
  root = tmp_path_factory.mktemp("bad")
  llp = workspace / "runs" / "p"
  notrun = root / "notrun"
  notrun.mkdir()
  (notrun / "notes.txt").write_text("not a run\n")
  corrupt = root / "corrupt"
  shutil.copytree(llp, corrupt)
  shutil.rmtree(corrupt / "llp")
  (corrupt / "llp").mkdir()
  for name in ("_METADATA", "manifest.ocdbt", "_CHECKPOINT_METADATA", "garbage.bin"):
    (corrupt / "llp" / name).write_bytes(os.urandom(64))
  antcfg = root / "antcfg"   # the point LLP under a config that says ant: obs sizes clash
  shutil.copytree(llp, antcfg)
  meta = json.loads((antcfg / "config.json").read_text())
  meta["config"]["env"] = "ant"
  (antcfg / "config.json").write_text(json.dumps(meta))
  existing = root / "existing"
  existing.mkdir()
  (existing / "keep.txt").write_text("keep me\n")
  archives = root / "archives"   # --llp archives that hold no single safe run
  archives.mkdir()
  (archives / "notes.tgz").write_text("not a tar\n")
  with tarfile.open(archives / "two-runs.tgz", "w:gz") as tar:
    tar.add(llp, arcname="runs/a")
    tar.add(llp, arcname="runs/b")
  (archives / "truncated.tgz").write_bytes((archives / "two-runs.tgz").read_bytes()[:2000])
  with tarfile.open(archives / "notes-only.tar.gz", "w:gz") as tar:
    tar.add(notrun / "notes.txt", arcname="runs/x/notes.txt")
  with tarfile.open(archives / "escape.tar", "w") as tar:
    tar.add(llp, arcname="runs/p")
    tar.add(notrun / "notes.txt", arcname="../escape.txt")
  paths = dict(llp=llp, notrun=notrun, corrupt=corrupt, antcfg=antcfg, existing=existing,
               archives=archives)
  watched = [workspace / "runs", notrun, corrupt, antcfg, existing, archives]

  def one(case):
    """In-process (start-up is most of a subprocess's cost); a few cases also in a subprocess."""
    case_id, argv = case
    cwd = root / "cwd" / case_id
    cwd.mkdir(parents=True)
    argv = [a.format(**paths) for a in argv]
    if case_id in SUBPROCESS_CASES:
      return case_id, run_cli(argv, cwd=cwd, timeout=300), cwd
    out, err, old = io.StringIO(), io.StringIO(), os.getcwd()
    os.chdir(cwd)
    try:
      with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
          code = cli.main(argv)
        except SystemExit as e:
          code = e.code
        except Exception:  # pylint: disable=broad-except
          err.write(traceback.format_exc())
          code = -1
    finally:
      os.chdir(old)
    return case_id, subprocess.CompletedProcess(argv, code, out.getvalue(), err.getvalue()), cwd

  before = [snapshot(p) for p in watched]
  results = {case_id: (proc, cwd) for case_id, proc, cwd in map(one, BAD_CASES)}
  after = [snapshot(p) for p in watched]
  assert after == before, "a bad invocation changed a prepared folder or an existing run"
  return results


@pytest.mark.parametrize("case_id", [c[0] for c in BAD_CASES])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(bad_results, case_id):
  proc, cwd = bad_results[case_id]
  report = f"{case_id}: exit {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
  assert proc.returncode == 2, report
  assert "Traceback" not in proc.stdout + proc.stderr, report
  lines = proc.stderr.splitlines()
  assert len(lines) == 1 and lines[0].startswith("hyperjax: error:"), report
  assert os.listdir(cwd) == [], f"{case_id} wrote {os.listdir(cwd)} (no runs/ on bad input)"
  if case_id in EXPECTED_IN_MESSAGE:
    assert EXPECTED_IN_MESSAGE[case_id] in lines[0], report


def test_a_file_system_error_while_running_is_one_line_exit_1(monkeypatch, capsys):
  """Past the input checks (a full disk, a folder made read-only mid-run): the OS's message and
  the path on one line, exit 1, no traceback."""
  from hyperjax import commands

  def full_disk(args):
    raise OSError(28, "No space left on device", "runs/p/metrics.csv")

  monkeypatch.setattr(commands, "pretrain", full_disk)
  assert cli.main(["pretrain", *POINT]) == 1
  err = capsys.readouterr().err
  assert err == "hyperjax: error: No space left on device: runs/p/metrics.csv\n"


def test_no_accelerator_message_names_the_cpu_preset(bad_results):
  proc, _ = bad_results["cpu-preset"]
  assert "CPU preset" in proc.stdout + proc.stderr
  assert proc.returncode == 2 and "steps=1 is too few" in proc.stderr


def test_dash_direction_values_are_not_taken_for_options():
  assert cli._attach_dash_directions(["transfer", "--dir", "-x", "--method", "hlp"]) == [
      "transfer", "--dir=-x", "--method", "hlp"]
  assert cli._attach_dash_directions(["pretrain", "--direction", "-y,+x"]) == [
      "pretrain", "--direction=-y,+x"]
  assert cli._attach_dash_directions(["transfer", "--dir", "--method"]) == [
      "transfer", "--dir", "--method"]   # still "expected one argument"
  args = cli.build_parser().parse_args(cli._attach_dash_directions(["transfer", "--dir", "-x"]))
  assert args.dirs == "-x"


# Fuzz: invalid combinations, in-process (validation only, nothing compiles) -----------------------

# Each case takes exactly one of these: values the config refuses whatever the other options are.
ALWAYS_INVALID = [
    ("--steps", "0"), ("--steps", "-5"), ("--num-envs", "0"), ("--num-envs", "-3"),
    ("--gamma", "1.0"), ("--gamma", "0"), ("--gamma", "nan"), ("--gamma", "-0.5"),
    ("--tau", "0"), ("--tau", "1.5"), ("--tau", "nan"), ("--preset", "nope"), ("--env", "nope"),
    ("--direction", "+z"), ("--direction", "north"), ("--direction", ""), ("--direction", "nan"),
    ("--direction", "inf"), ("--modulation", "nope"), ("--actor-lr", "0"), ("--critic-lr", "inf"),
    ("--n-step", "0"), ("--lora-rank", "-1"), ("--warmup-steps", "-1"), ("--episode-length", "0"),
    ("--actor-hidden", "()"), ("--critic-hidden", "0,64"), ("--modulate-layers", "7"),
    ("--seeds", "0"), ("--num-envs", "many"), ("--obs-norm", "maybe"), ("--no-such-flag", "1"),
    ("--expl-noise", "-1"), ("--reward-scale", "nan"), ("--max-grad-norm", "-1"),
    ("--warmup-actions", "random"), ("--critic-warmup-steps", "-1"), ("--actor-anchor", "-1"),
]
JUNK = ["", " ", "abc", "1e400", "-inf", "1,2", "()", "none", "true", "off", "x", "+x", "-x", "+z",
        "ü", "--", "1_000", "0x10", "64x64"]
NUMBERS = ["0", "1", "2", "-1", "7", "64", "0.5", "3.5", "1e9", "nan", "inf"]   # reach validation


def _fuzz_cases(n=40, seed=0):
  rng = random.Random(seed)
  options = [a for a in cli.build_parser()._subparsers._group_actions[0].choices["pretrain"]
             ._option_string_actions if a.startswith("--") and a != "--help"
             and a not in ("--compile-cache", "--deterministic")]   # process-wide: not in-process
  cases = []
  for _ in range(n):
    bad_option, bad_value = rng.choice(ALWAYS_INVALID)
    pairs = [[bad_option, bad_value]]
    for option in rng.sample([o for o in options if o != bad_option], rng.randint(0, 3)):
      pairs.append([option] if option in ("--force", "--quiet") else
                   [option, rng.choice(NUMBERS if rng.random() < 0.6 else JUNK)])
    rng.shuffle(pairs)
    cases.append(["pretrain", *POINT, *[a for pair in pairs for a in pair]])
  return cases


def test_fuzzed_invalid_arguments_never_crash(tmp_path, monkeypatch, capsys):
  monkeypatch.chdir(tmp_path)
  for argv in _fuzz_cases():
    try:
      code = cli.main(argv)
    except SystemExit as e:   # argparse errors leave through _Parser.error
      code = e.code
    except Exception as e:  # pylint: disable=broad-except
      pytest.fail(f"{argv} raised {type(e).__name__}: {e}")
    err = capsys.readouterr().err
    assert code == 2, f"{argv}: exit {code}\n{err}"
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("hyperjax: error:"), f"{argv}: {err!r}"
    assert os.listdir(tmp_path) == [], f"{argv} wrote {os.listdir(tmp_path)}"


def test_force_clears_the_earlier_runs_outputs_and_nothing_else(tmp_path):
  from hyperjax import runio
  out = tmp_path / "run"
  for d in ("tb", "ckpt/hlp/chunk-000001", "llp", "hlp-film", "hlp-film-obs_stats", "finetune",
            "finetune.tmp", "mine"):
    (out / d).mkdir(parents=True)
  for f in ("config.json", "metrics.csv", "methods_done.json", "methods_done.json.tmp",
            "notes.txt", "mine.tmp", "mine/keep.txt"):
    (out / f).write_text("old\n")
  with pytest.raises(ValueError, match="already exists"):
    runio.new_run_dir("transfer", str(out))
  assert len(os.listdir(out)) == 14   # refused: nothing touched
  assert runio.new_run_dir("transfer", str(out), force=True) == str(out)
  # Stale metrics rows would otherwise be pooled with the new run's (a killed run's rows were).
  assert sorted(os.listdir(out)) == ["mine", "mine.tmp", "notes.txt"]
  assert (out / "mine" / "keep.txt").read_text() == "old\n"
  (tmp_path / "file").write_text("x")
  with pytest.raises(ValueError, match="not a directory"):
    runio.new_run_dir("transfer", str(tmp_path / "file"), force=True)
