"""Resume after `kill -9`: the same final params and metrics.csv rows as an uninterrupted run
(bitwise on the CPU), safe checkpoint writes, torn metrics rows, and the non-finite guard."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hyperjax import checkpoint, runio

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARGS = ["pretrain", "--preset", "smoke", "--env", "point", "--steps", "32000", "--ckpt-every", "1",
        "--quiet"]
# ARGS train for 10 chunks: those runs (the reference, the killed one and its resume, all three
# with the same flags; the divergence test's, which compiles the same programs) compile at XLA's
# backend optimisation level 1, not the suite's 0 (see tests/conftest.py), as its code runs ~4x
# faster: a warm-cache run of ARGS took 13.3 s of CPU against 24.1 s (this project's 2-core CPU,
# 2026-12-24).


def _env(long_run=False):
  env = dict(os.environ, PYTHONPATH=REPO, JAX_PLATFORMS="cpu")
  if long_run:
    env["XLA_FLAGS"] = env["HYPERJAX_TEST_LONG_RUN_XLA_FLAGS"]   # set by tests/conftest.py
  return env


def _cli(args, cwd, long_run=False, **kw):
  return subprocess.run([sys.executable, "-m", "hyperjax", *args], cwd=cwd,
                        env=_env(long_run), capture_output=True, text=True, timeout=600, **kw)


def _rows_without_wall(run_dir):
  with open(os.path.join(run_dir, "metrics.csv")) as f:
    rows = list(csv.DictReader(f))
  return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
  cwd = tmp_path_factory.mktemp("ref")
  out = _cli(ARGS + ["--out", "ref"], cwd, long_run=True)
  assert out.returncode == 0, out.stderr
  return cwd / "ref"


def _kill_when(cwd, name, ready, args=ARGS, long_run=False):
  """Starts ``hyperjax *args --out name`` in ``cwd`` and SIGKILLs it once ``ready(run_dir)``."""
  proc = subprocess.Popen([sys.executable, "-m", "hyperjax", *args, "--out", name], cwd=cwd,
                          env=_env(long_run), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
  deadline = time.time() + 300
  while time.time() < deadline and proc.poll() is None and not ready(cwd / name):
    time.sleep(0.05)
  assert proc.poll() is None, "the run finished before it could be killed"
  proc.send_signal(signal.SIGKILL)
  proc.wait()


def _ckpts(run):
  d = run / "ckpt"
  return sorted(os.listdir(d)) if d.is_dir() else []


@pytest.mark.parametrize("moment", ["after_2_checkpoints", "mid_checkpoint_write"])
def test_kill_and_resume_matches_uninterrupted_run(reference, tmp_path, moment):
  if moment == "after_2_checkpoints":
    ready = lambda run: "chunk-000002" in _ckpts(run)
  elif moment == "mid_checkpoint_write":
    ready = lambda run: any(c.endswith(".tmp") for c in _ckpts(run)) and len(_ckpts(run)) >= 2
  _kill_when(tmp_path, "run", ready, long_run=True)
  run = tmp_path / "run"
  assert not (run / "llp").exists()
  if (run / "metrics.csv").exists():
    runio.read_metrics(str(run / "metrics.csv"))   # loadable after the kill, torn row or not
  out = _cli(["pretrain", "--resume", str(run), "--quiet"], tmp_path, long_run=True)
  assert out.returncode == 0, out.stderr
  assert _rows_without_wall(run) == _rows_without_wall(reference)
  _, ref = checkpoint.load_llp(str(reference))
  _, got = checkpoint.load_llp(str(run))
  import jax
  for a, b in zip(jax.tree.leaves(ref), jax.tree.leaves(got)):
    np.testing.assert_array_equal(a, b)


# Transfer on the point env from a 1-chunk smoke LLP, shrunk for speed (20-step episodes, 8 envs,
# 20 iterations a chunk): two methods of 4 chunks each, on 2 runs (+x, -y), checkpointing after
# every chunk.
SMALL = ["--preset", "smoke", "--env", "point", "--num-envs", "8", "--eval-every", "160",
         "--warmup-steps", "160", "--num-eval-envs", "4", "--buffer-size", "4096",
         "--batch-size", "32"]
TRANSFER_ARGS = ["transfer", *SMALL, "--steps", "800", "--dir", "+x,-y",
                 "--method", "hlp,finetune", "--seeds", "1", "--ckpt-every", "1", "--quiet"]
TRANSFER_METHODS = ("hlp", "finetune")


@pytest.fixture(scope="module")
def small_llp(tmp_path_factory):
  cwd = tmp_path_factory.mktemp("llp")
  out = _cli(["pretrain", *SMALL, "--episode-length", "20", "--steps", "320", "--ckpt-every", "0",
              "--quiet", "--out", "llp"], cwd)
  assert out.returncode == 0, out.stderr
  return cwd / "llp"


@pytest.fixture(scope="module")
def transfer_reference(small_llp, tmp_path_factory):
  cwd = tmp_path_factory.mktemp("transfer_ref")
  out = _cli(TRANSFER_ARGS + ["--llp", str(small_llp), "--out", "ref"], cwd)
  assert out.returncode == 0, out.stderr
  ref = cwd / "ref"
  assert sorted(json.loads((ref / "methods_done.json").read_text())) == sorted(TRANSFER_METHODS)
  return ref


def _assert_same_saved_params(ref, run):
  """Every method's saved policy params and observation statistics are bitwise equal."""
  import jax
  for method in TRANSFER_METHODS:
    for name in (method, f"{method}-obs_stats"):
      want, got = checkpoint.load_tree(str(ref / name)), checkpoint.load_tree(str(run / name))
      assert jax.tree.structure(want) == jax.tree.structure(got), name
      for a, b in zip(jax.tree.leaves(want), jax.tree.leaves(got)):
        np.testing.assert_array_equal(a, b, err_msg=name)


def test_transfer_kill_in_second_method_and_resume_matches_uninterrupted_run(
    small_llp, transfer_reference, tmp_path):
  ready = lambda run: checkpoint.latest_state(str(run / "ckpt" / "finetune")) is not None
  _kill_when(tmp_path, "run", ready, TRANSFER_ARGS + ["--llp", str(small_llp)])
  run = tmp_path / "run"
  # Killed inside the second method: the first is done and saved, the second is not.
  assert list(json.loads((run / "methods_done.json").read_text())) == ["hlp"]
  assert (run / "hlp").is_dir() and not (run / "finetune").exists()
  runio.read_metrics(str(run / "metrics.csv"))
  out = _cli(["transfer", "--resume", str(run), "--quiet"], tmp_path)
  assert out.returncode == 0, out.stderr
  rows = _rows_without_wall(run)
  assert rows == _rows_without_wall(transfer_reference)
  # 2 runs x (4 chunks + the final evaluation) per method, nothing repeated or missing.
  assert [r["method"] for r in rows] == ["hlp"] * 10 + ["finetune"] * 10
  assert sorted(json.loads((run / "methods_done.json").read_text())) == sorted(TRANSFER_METHODS)
  _assert_same_saved_params(transfer_reference, run)


def test_transfer_resume_after_kill_between_saving_params_and_marking_done(transfer_reference,
                                                                           tmp_path):
  # The moments between checkpoint.save_tree(RUN_DIR/finetune) and the methods_done.json update
  # are too short to hit with a real kill; make the directory that a kill there (here: before
  # finetune-obs_stats/ is written) leaves.
  run = tmp_path / "run"
  shutil.copytree(transfer_reference, run)
  done = json.loads((run / "methods_done.json").read_text())
  (run / "methods_done.json").write_text(json.dumps({"hlp": done["hlp"]}))
  shutil.rmtree(run / "finetune-obs_stats")
  out = _cli(["transfer", "--resume", str(run), "--quiet"], tmp_path)
  assert out.returncode == 0, out.stderr
  assert _rows_without_wall(run) == _rows_without_wall(transfer_reference)
  _assert_same_saved_params(transfer_reference, run)


def test_resume_refuses_bad_directories(tmp_path, reference, capsys):
  from hyperjax.cli import main
  for target, expected in ((tmp_path / "missing", "not a run directory"),
                           (reference, "already complete")):
    assert main(["pretrain", "--resume", str(target)]) == 2
    err = capsys.readouterr().err
    assert expected in err and len(err.strip().splitlines()) == 1


def test_newest_complete_checkpoint_wins_over_a_torn_one(tmp_path):
  import jax.numpy as jnp
  state = {"a": jnp.arange(3.0), "b": [jnp.ones((2, 2))], "empty": jnp.zeros((4, 0))}   # MJX has such
  checkpoint.save_state(str(tmp_path), 1, state, dict(chunks_done=1, wall_s=1.0, metrics_bytes=5))
  os.makedirs(tmp_path / "chunk-000002.tmp")          # a write killed half-way
  (tmp_path / "chunk-000002.tmp" / "garbage").write_text("x")
  latest = checkpoint.latest_state(str(tmp_path))
  assert latest.endswith("chunk-000001")
  restored, progress = checkpoint.load_state(latest, state)
  np.testing.assert_array_equal(restored["b"][0], state["b"][0])
  assert restored["empty"].shape == (4, 0)
  assert progress["chunks_done"] == 1


def test_torn_last_row_is_dropped(tmp_path):
  w = runio.MetricsWriter(str(tmp_path), tensorboard=False)
  w.write([dict(method="pretrain", direction="any", seed=0, env_steps=10, eval_return=1.5)])
  with open(w.path, "a") as f:
    f.write("pretrain,any,0,20,2.")   # killed mid-row
  rows = runio.read_metrics(w.path)
  assert len(rows) == 1 and rows[0]["eval_return"] == 1.5


def test_divergence_stops_with_one_line_and_keeps_last_good_checkpoint(tmp_path):
  out = _cli(["pretrain", "--preset", "smoke", "--env", "point", "--steps", "32000",
              "--ckpt-every", "1", "--critic-lr", "1e30", "--actor-lr", "1e30", "--quiet",
              "--out", "div"], tmp_path, long_run=True)   # ARGS' programs: the rates are traced
  assert out.returncode == 3, out.stderr
  lines = [l for l in out.stderr.splitlines() if l.startswith("hyperjax:")]
  assert len(lines) == 1 and "non-finite" in lines[0] and "env step" in lines[0], out.stderr
  assert "Traceback" not in out.stderr
  run = tmp_path / "div"
  assert not (run / "llp").exists()
  latest = checkpoint.latest_state(str(run / "ckpt"))
  if latest is not None:   # every saved checkpoint is finite
    flat = checkpoint.load_tree(os.path.join(latest, "state"))
    assert all(np.all(np.isfinite(v)) for v in flat.values() if v.dtype.kind == "f")
