"""``experiments/bench.py --tiny`` and ``experiments/profile_update.py --tiny`` end to end on the
CPU: what they write (no timing is asserted), and the flag choice of ``profile_update --pick``."""

import importlib.util
import json
import math
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRAINER_HEADER = "| trainer | time to threshold (s, compile incl.) | env steps | best eval return |"


def _run(script, *args, timeout=600):
  env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONWARNINGS="ignore")
  return subprocess.run([sys.executable, os.path.join("experiments", script), *args], cwd=REPO,
                        env=env, capture_output=True, text=True, timeout=timeout)


def _experiment_module(name):
  """experiments/<name>.py imported as a module (the folder is not a package)."""
  spec = importlib.util.spec_from_file_location(
      name, os.path.join(REPO, "experiments", f"{name}.py"))
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
  """One tiny bench of every part but `env` (Brax's MJX Ant; not a CPU test): its JSON and table."""
  out = tmp_path_factory.mktemp("bench")
  (out / "B.md").write_text(BENCHMARKS_BEFORE)
  proc = _run("bench.py", "--tiny", "--parts", "train,brax,seeds,det", "--out", str(out),
              "--benchmarks-md", str(out / "B.md"))
  assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
  results = json.loads((out / "bench.json").read_text())
  return results, (out / "bench.md").read_text(), out


BENCHMARKS_BEFORE = "# Benchmarks\n\nIntro.\n\n## An older section\n\nOld numbers.\n"


def test_bench_puts_its_table_into_the_benchmarks_md_block_and_from_json_replaces_it(bench,
                                                                                   tmp_path):
  """The table (card, jax, date, command first) goes into a marked block before the file's
  first section, the rest kept; --from-json re-renders a bench.json into the same block (one
  block, not two) and runs nothing; a broken block is a one-line error before anything runs."""
  bench_mod = _experiment_module("bench")
  _, table, out = bench
  text = (out / "B.md").read_text()
  block = "\n".join([bench_mod.BLOCK_BEGIN, "## The latest `make bench` run", "", table.rstrip("\n"),
                     bench_mod.BLOCK_END])
  assert text == "# Benchmarks\n\nIntro.\n\n" + block + "\n\n## An older section\n\nOld numbers.\n"
  assert table.startswith("Card: cpu; jax ")
  again = tmp_path / "again"
  proc = _run("bench.py", "--from-json", str(out / "bench.json"), "--out", str(again),
              "--benchmarks-md", str(out / "B.md"), timeout=60)
  assert proc.returncode == 0, proc.stderr[-2000:]
  assert (out / "B.md").read_text() == text and (again / "bench.md").read_text() == table
  assert sorted(os.listdir(again)) == ["bench.md", "bench.png"]   # the tiny run has curves
  fresh = tmp_path / "new.md"   # no file yet: a title and the block
  bench_mod.update_benchmarks_md("T\n", str(fresh))
  assert fresh.read_text() == "# Benchmarks\n\n" + "\n".join(
      [bench_mod.BLOCK_BEGIN, "## The latest `make bench` run", "", "T", bench_mod.BLOCK_END]) + "\n"
  broken = tmp_path / "broken.md"
  broken.write_text("# B\n\n" + bench_mod.BLOCK_BEGIN + "\nhalf a block\n")
  proc = _run("bench.py", "--tiny", "--parts", "train", "--out", str(tmp_path / "b"),
              "--benchmarks-md", str(broken), timeout=60)
  assert proc.returncode != 0 and not (tmp_path / "b").exists()
  assert proc.stderr.strip().splitlines()[-1].startswith(
      f"bench.py: {broken} has a broken `make bench` block")
  proc = _run("bench.py", "--from-json", str(broken), "--out", str(tmp_path / "c"), timeout=60)
  assert proc.returncode != 0 and proc.stderr.strip().splitlines()[-1].startswith(
      f"bench.py: --from-json {broken} is not a bench.json")


def test_bench_tiny_writes_every_requested_part(bench):
  results, _, _ = bench
  for key in ("ours", "brax_ppo", "brax_sac", "seeds", "determinism"):
    assert key in results, key
  assert "env" not in results   # not requested
  assert results["info"]["backend"] == "cpu"


def test_bench_time_to_threshold_entries_are_consistent(bench):
  results, table, _ = bench
  for key, trainer in (("ours", "hyperjax DDPG (twin critics)"), ("brax_ppo", "brax ppo"),
                       ("brax_sac", "brax sac")):
    r = results[key]
    assert r["trainer"] == trainer
    steps = [c[0] for c in r["curve"]]
    assert steps and steps == sorted(steps), (key, steps)
    if r["reached"] is not None:   # reached means at or above the threshold
      assert r["reached"]["eval_return"] >= r["threshold"]
      assert r["reached"]["env_steps"] in steps
    assert f"| {trainer} |" in table
  # Brax's trainers ran to the end: the evaluation before training and the one after it.
  assert len(results["brax_ppo"]["curve"]) == 2 and len(results["brax_sac"]["curve"]) == 2
  assert TRAINER_HEADER in table


def test_bench_ours_is_the_trainers_own_stop_by_its_256_episode_evaluation(bench):
  """By default our entry is known the trainer's way (`--target-check 1000 --final-eval-envs
  256`): the point task's first row is within 1,000 of the tiny threshold, so the params are
  checked at once over 256 episodes, and the check (the run's final evaluation, the curve's last
  entry) is what reached it; the table says how it was measured."""
  results, table, _ = bench
  ours = results["ours"]
  assert ours["target_check"] == 1000.0 and ours["final_eval_envs"] == 256
  assert ours["reached"] is not None
  assert (ours["reached"]["env_steps"], ours["reached"]["wall_s"]) == tuple(ours["curve"][-1][::2])
  assert ("hyperjax's time to threshold: the trainer's own stop (`--target-return --target-check "
          "1000 --final-eval-envs 256`): after a row (10 episodes") in table


def test_threshold_watch_takes_any_row_and_final_reached_only_the_last():
  """A row whose mean is at or above the threshold reaches it for the watch; under the trainer's
  rule with final_eval_envs only the last entry (the final evaluation) does, and only at or
  above."""
  bench = _experiment_module("bench")
  rows = [dict(env_steps=10, eval_return=120.0), dict(env_steps=10, eval_return=90.0)]
  watch = bench._ThresholdWatch(100.0, 0.0, stop=False)
  watch.write(rows)   # mean 105
  assert watch.reached["env_steps"] == 10 and watch.reached["eval_return"] == 105.0
  curve = [(10, 105.0, 1.0), (20, 99.5, 2.0)]
  assert bench.final_reached(curve, 100.0) is None   # a row passed; the final evaluation did not
  assert bench.final_reached(curve, 99.5) == dict(env_steps=20, wall_s=2.0, eval_return=99.5)
  assert bench.final_reached([], 0.0) is None


def test_bench_ours_with_a_trace_cache_stores_its_programs_and_loads_them_again(tmp_path):
  """`--trace-cache DIR` reaches the trainer: the first run stores its four programs there, the
  second loads them and, on the CPU, reaches the threshold at the same env steps and return."""
  bench = _experiment_module("bench")
  logs = []
  runs = [bench.bench_ours("smoke", 100.0, 600.0, 1, logs.append, "point", target_check=1000.0,
                           final_eval_envs=16, trace_cache=str(tmp_path / "tc"))
          for _ in range(2)]
  stored = sorted(name.split("-")[0] for name in os.listdir(tmp_path / "tc"))
  assert stored == ["chunk", "evaluate", "init", "warmup"], stored
  first, second = (r["reached"] for r in runs)
  assert first is not None and first["env_steps"] == second["env_steps"]
  assert first["eval_return"] == pytest.approx(second["eval_return"], abs=1e-4)
  assert runs[0]["measure"].endswith("with `--trace-cache` (a repeated run loads its programs: a "
                                     "warm compile)")


def test_ours_from_run_judges_a_gpu_run_as_its_trainer_did(tmp_path):
  """Two committed GPU runs (their config.json and metrics.csv): seed 81 (fifty-ninth GPU
  session) had a 16-episode row of 6,114.3, checked at once over 256 episodes (5,994.8), and
  ran on: with final_eval_envs 256 it did not reach 6,000 (the rule until now took the row).
  Seed 84 (sixtieth) was stopped by a 256-episode check of 6,043.8 after 97.4 s. The same run
  relabelled final_eval_envs 0 is read by its rows again."""
  import tarfile
  bench = _experiment_module("bench")
  for tgz in ("gpu-2026-12-25-s59/call3-pre-s81.tgz", "gpu-2026-12-25-s60/call1-pre-s84.tgz"):
    with tarfile.open(os.path.join(REPO, "docs", tgz)) as tar:
      tar.extractall(tmp_path, filter="data")
  s81 = bench.ours_from_run(str(tmp_path / "pre-s81"), 6000.0, lambda s: None)
  assert s81["reached"] is None and s81["final_eval_envs"] == 256
  assert max(c[1] for c in s81["curve"]) == pytest.approx(6114.27)
  assert s81["curve"][-1][1] == pytest.approx(5994.84)
  s84 = bench.ours_from_run(str(tmp_path / "pre-s84"), 6000.0, lambda s: None)
  assert s84["reached"] == dict(env_steps=90_324_992, wall_s=97.441, eval_return=6043.82)
  assert s84["target_check"] == 2000.0 and "within 2,000 of the threshold" in s84["measure"]
  config = json.loads((tmp_path / "pre-s81" / "config.json").read_text())
  config["config"]["final_eval_envs"] = 0
  (tmp_path / "pre-s81" / "config.json").write_text(json.dumps(config))
  by_rows = bench.ours_from_run(str(tmp_path / "pre-s81"), 6000.0, lambda s: None)
  assert by_rows["reached"]["eval_return"] == pytest.approx(6114.27)
  assert by_rows["reached"]["env_steps"] < s81["curve"][-1][0]
  assert s81["measure"].startswith("the trainer's own stop (`--target-return --target-check 1000 "
                                   "--final-eval-envs 256`)")
  del config["stopping"]   # a run from before config.json recorded them
  (tmp_path / "pre-s81" / "config.json").write_text(json.dumps(config))
  assert bench.ours_from_run(str(tmp_path / "pre-s81"), 6000.0, lambda s: None)[
      "measure"].startswith("read from a finished run (its config.json records no stopping "
                            "options): the first row (16 episodes")


def test_bench_wall_clock_table_gives_each_trainer_its_return_known_by_then(bench):
  """Equal wall-clock: each column holds the eval return last known by that second ('-'
  before the trainer's first eval), up to the last eval of any trainer."""
  bench_mod = _experiment_module("bench")
  curve = [(0, 10.0, 5.0), (100, 50.0, 65.0), (200, 90.0, 130.0)]
  assert [bench_mod.return_at(curve, t) for t in (4.9, 5.0, 64.0, 65.0, 1e9)] == [
      None, 10.0, 10.0, 50.0, 90.0]
  # Round steps, at most 8 columns, the last at or past the last eval of any curve.
  assert bench_mod.wall_clock_times([curve, [(0, 1.0, 400.0)]]) == [60.0 * k for k in range(1, 8)]
  assert bench_mod.wall_clock_times([curve]) == [20.0 * k for k in range(1, 8)]   # 130 s
  assert bench_mod.wall_clock_times([[(0, 1.0, 306.0)]]) == [60.0 * k for k in range(1, 7)]
  assert bench_mod.wall_clock_times([[(0, 1.0, 7.5)]]) == [1.0 * k for k in range(1, 9)]
  assert len(bench_mod.wall_clock_times([[(0, 1.0, 1e5)]])) == 8
  assert bench_mod.wall_clock_times([[]]) == []
  # A run that ended at 130 s: its last return at 140 s, "ended" from 160 s on.
  assert [bench_mod._wall_clock_cell(curve, t, 20.0) for t in (0.0, 140.0, 160.0)] == [
      "-", "90", "ended"]
  results, table, out = bench
  lines = table.splitlines()
  head = next(i for i, line in enumerate(lines) if line.startswith("| eval return known at"))
  times = [float(t) for t in lines[head].split("|")[2:-1]]
  for key in ("ours", "brax_ppo", "brax_sac"):
    r = results[key]
    row = next(line for line in lines[head + 2:head + 5] if line.startswith(f"| {r['trainer']} |"))
    cells = [c.strip() for c in row.split("|")[2:-1]]
    expect = [bench_mod.return_at(r["curve"], t) for t in times]
    ended = [t - times[0] >= r["curve"][-1][2] for t in times]
    assert cells == ["ended" if e else "-" if v is None else f"{v:.0f}"
                     for v, e in zip(expect, ended)], (key, cells)
  assert max(times) >= max(r["curve"][-1][2] for r in (results["ours"], results["brax_ppo"]))
  assert (out / "bench.png").stat().st_size > 0


def test_bench_seed_scaling_is_relative_to_one_seed(bench):
  results, table, _ = bench
  rows = results["seeds"]
  assert [r["seeds"] for r in rows] == [1, 2]
  assert rows[0]["ratio_to_1"] == 1.0
  for r in rows:
    assert r["chunk_s"] > 0 and math.isfinite(r["chunk_s"])
    assert r["ratio_to_1"] == pytest.approx(r["chunk_s"] / rows[0]["chunk_s"])
    # The chunk program holds every seed's replay buffer (point env: 4-dim obs, 2-dim action).
    assert r["buffer_gb"] == pytest.approx(32_768 * r["seeds"] * 4 * 13 / 2**30)
    assert r["chunk_memory_gb"] >= r["buffer_gb"]
  assert rows[1]["chunk_memory_gb"] > 1.8 * rows[0]["chunk_memory_gb"]
  assert "| seeds | s per chunk | ratio to 1 seed |" in table
  assert "| chunk program memory (GiB) |" in table


def test_seed_scaling_hands_over_its_rows_after_every_seed_count(monkeypatch):
  """bench.py saves after each seed count (so that a call cut off by its timeout keeps them).
  The training is a stand-in that reports its chunks (the fixture's bench runs the real one):
  each row is its own seed count's run, handed over as soon as that run ends."""
  from hyperjax import runner
  bench = _experiment_module("bench")
  calls = []

  def fake_run_training(cfg, env, policy, keys, hps, task, labels, writer, quiet):
    calls.append(len(keys))
    for chunk in range(3):
      writer.write([dict(env_steps=(chunk + 1) * cfg.num_envs, eval_return=0.0)] * len(keys))
    return runner.RunResult(None, [], {}, wall_s=1.0, compile_s=10.0 * len(keys),
                            memory=dict(peak_bytes=2**30 * len(keys)))

  monkeypatch.setattr(runner, "run_training", fake_run_training)
  seen = []
  rows = bench.bench_seed_scaling("smoke", [1, 2], lambda s: None, "point", chunks=2,
                                  on_rows=lambda rows: seen.append([dict(r) for r in rows]))
  assert calls == [1, 2]
  assert [[r["seeds"] for r in handed] for handed in seen] == [[1], [1, 2]]
  assert seen[1] == rows and seen[0] == rows[:1]
  assert [(r["compile_s"], r["chunk_memory_gb"]) for r in rows] == [(10.0, 1.0), (20.0, 2.0)]


def test_bench_determinism_is_bitwise_on_the_cpu(bench):
  results, table, _ = bench
  det = results["determinism"]
  assert det["bitwise_equal"] is True
  assert det["max_abs_param_diff"] == 0.0
  first, second = det["final_eval_returns"]
  assert first == second
  assert "bitwise equal: True" in table


@pytest.mark.tools
def test_profile_update_tiny_and_pick(tmp_path):
  proc = _run("profile_update.py", "--tiny", "--out", str(tmp_path))
  assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
  data = json.loads((tmp_path / "profile_update.json").read_text())
  rows = data["rows"]
  assert len(rows) == 2 and data["preset"] == "smoke"
  for r in rows:
    assert r["ms_per_iter"] > 0 and r["finite"] is True
    assert r["ms_per_update"] == pytest.approx(r["ms_per_iter"] / r["updates_per_step"])
  pick = _run("profile_update.py", "--pick", str(tmp_path / "profile_update.json"), timeout=120)
  assert pick.returncode == 0, pick.stderr
  # The tiny profile holds one same-learning variant, the baseline itself: no flags to add, and
  # nothing else on stdout (experiments/gpu_call1.sh splices it into a command line).
  assert pick.stdout == "\n"
  # A profile cut off before it wrote anything: no flags, a note on stderr, not a traceback.
  missing = _run("profile_update.py", "--pick", str(tmp_path / "none.json"), timeout=120)
  assert missing.returncode == 0 and missing.stdout == "\n"
  assert "no flags" in missing.stderr and "Traceback" not in missing.stderr


def test_pick_flags_takes_the_fastest_same_learning_variant_only_past_the_margin(tmp_path):
  profile = _experiment_module("profile_update")
  base, unroll, bf16_unroll = profile.SAME_LEARNING[0], "static, unroll 4", "static, bf16, unroll 4"
  other = "static, 2 updates x batch 32768"   # learns differently: never picked

  def pick(times):
    rows = [dict(variant=name, ms_per_iter=ms,
                 critic_dtype="bfloat16" if "bf16" in name else "float32")
            for name, ms in times.items()]
    path = tmp_path / "profile.json"
    path.write_text(json.dumps(dict(rows=rows)))
    return profile.pick_flags(str(path))

  assert pick({base: 10.0, unroll: 5.0, bf16_unroll: 4.0, other: 1.0}) == (
      "--critic-dtype bfloat16 --update-unroll 4")
  assert pick({base: 10.0, unroll: 5.0, bf16_unroll: 6.0}) == "--update-unroll 4"
  assert pick({base: 10.0, unroll: 9.5}) == ""          # within the 10% margin
  assert pick({unroll: 1.0}) == ""                       # no baseline to compare with
  assert pick({base: 10.0, "static, flat optimizer": 8.0}) == "--flat-optimizer true"
  per_array = "static, per-array optimizer (before the tenth GPU session)"
  assert pick({base: 10.0, per_array: 8.0}) == "--flat-optimizer false"


def test_brax_caps_per_agent_and_their_errors():
  bench = _experiment_module("bench")
  assert bench.parse_caps("", 600) == {"ppo": 600.0, "sac": 600.0}
  assert bench.parse_caps("ppo:300, sac:150", 600) == {"ppo": 300.0, "sac": 150.0}
  assert bench.parse_caps("sac:90", 600) == {"ppo": 600.0, "sac": 90.0}
  for bad in ("ppo", "td3:10", "ppo:-1", "ppo:ten"):
    with pytest.raises(SystemExit, match="--brax-caps wants AGENT:SECONDS"):
      bench.parse_caps(bad, 600)


def test_brax_steps_scale_the_number_of_evals_with_the_budget():
  """--brax-steps: a budget beyond the published one keeps evaluations as far apart in env steps
  (PPO: 10 over 50M, every 5M; six times the budget, 60)."""
  bench = _experiment_module("bench")
  steps = bench.parse_caps("ppo:300000000", None, "--brax-steps", "STEPS", int)
  assert steps == {"ppo": 300_000_000, "sac": None}
  ppo = bench.brax_budget(bench.BRAX_PPO_ANT, steps["ppo"])
  assert (ppo["num_timesteps"], ppo["num_evals"]) == (300_000_000, 60)
  assert bench.brax_budget(bench.BRAX_SAC_ANT, None) == bench.BRAX_SAC_ANT
  assert bench.brax_budget(bench.BRAX_SAC_ANT, 1_000_000)["num_evals"] == 2   # 20 * 0.1, >= 2
  assert bench.BRAX_PPO_ANT["num_timesteps"] == 50_000_000   # the published setting, untouched
  for bad in ("ppo:3e8", "ppo:0", "sac", "td3:100"):
    with pytest.raises(SystemExit, match="--brax-steps wants AGENT:STEPS"):
      bench.parse_caps(bad, None, "--brax-steps", "STEPS", int)


def test_bench_parts_expand_brax_and_reject_unknown_ones(tmp_path):
  bench = _experiment_module("bench")
  assert bench.parse_parts("train,brax,seeds") == ["train", "ppo", "sac", "seeds"]
  assert bench.parse_parts("ppo, ppo") == ["ppo"]
  assert bench.parse_parts("sac,brax") == ["sac", "ppo"]
  for bad in ("", "trian", "env,,td3"):
    with pytest.raises(SystemExit, match="--parts wants a comma list of env, train, brax"):
      bench.parse_parts(bad)
  proc = _run("bench.py", "--tiny", "--parts", "seed", "--out", str(tmp_path / "b"), timeout=120)
  assert proc.returncode != 0
  assert proc.stderr.strip().splitlines()[-1] == (
      "bench.py: --parts wants a comma list of env, train, brax, ppo, sac, seeds, det, got 'seed'")
  assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("argv, message", [
    (["--env-sizes", "256,abc"], "--env-sizes wants a comma list of positive integers, got "
                                 "'256,abc'"),
    (["--seed-counts", "0,1"], "--seed-counts wants a comma list of positive integers, got '0,1'"),
    (["--seed-counts", ""], "--seed-counts wants a comma list of positive integers, got ''"),
    (["--time-cap", "-1"], "--time-cap wants a positive number of seconds, got -1.0"),
    (["--time-cap", "inf"], "--time-cap wants a positive number of seconds, got inf"),
    (["--threshold", "nan"], "--threshold wants a finite return, got nan"),
    (["--env-steps", "0"], "--env-steps wants a positive integer, got 0"),
    (["--preset", "nope"], "--preset wants one of smoke, cpu, paper, fast, got 'nope'"),
    (["--target-check", "-1"], "--target-check wants a finite margin >= 0 or 'off', got '-1'"),
    (["--target-check", "of"], "--target-check wants a finite margin >= 0 or 'off', got 'of'"),
    (["--final-eval-envs", "-1"], "--final-eval-envs wants an integer from 0 to 65536, got -1"),
    (["--trace-cache", "{file}"], "--trace-cache {file} exists and is not a directory"),
    (["--out", "{file}/b"], "cannot create output folder {file}/b: Not a directory"),
])
def test_bench_options_that_would_fail_later_are_one_line_errors_first(argv, message, tmp_path):
  """Refused before anything runs or is written (they were a traceback minutes in, or a run that
  could never reach its threshold or end); --tiny does not use the sizes, and still checks them."""
  bench = _experiment_module("bench")
  (tmp_path / "file").write_text("")
  argv = [a.replace("{file}", str(tmp_path / "file")) for a in argv]
  with pytest.raises(SystemExit) as e:
    bench.main(["--tiny", "--parts", "train", "--benchmarks-md", "off", *argv]
               + ([] if "--out" in argv else ["--out", str(tmp_path / "b")]))
  assert str(e.value) == "bench.py: " + message.replace("{file}", str(tmp_path / "file"))
  assert sorted(os.listdir(tmp_path)) == ["file"]


def test_bench_bad_brax_caps_is_a_one_line_error(tmp_path):
  proc = _run("bench.py", "--tiny", "--parts", "brax", "--brax-caps", "td3:5",
              "--out", str(tmp_path / "b"), timeout=120)
  assert proc.returncode != 0
  assert proc.stderr.strip().splitlines()[-1].startswith("bench.py: --brax-caps wants")
  assert not (tmp_path / "b" / "bench.json").exists()


@pytest.mark.tools
def test_compile_probe_times_the_cli_programs_and_applies_overrides():
  proc = _run("compile_probe.py", "--preset", "smoke", "--env", "point", "--chunks", "2",
              "--batch-size", "64", "--critic-hidden", "32,32", "--obs-norm", "false",
              timeout=180)
  assert proc.returncode == 0, proc.stderr[-2000:]
  out = json.loads(proc.stdout.strip().splitlines()[-1])
  assert out["overrides"] == {"env": "point", "batch_size": "64", "critic_hidden": "(32, 32)",
                              "obs_norm": "False"}
  assert out["compile_s"] > 0 and len(out["chunk_s"]) == 2
  # smoke: chunks of 3,200 env steps (100 iterations of 32 envs)
  assert out["env_steps_per_s"] == pytest.approx(3200 / out["chunk_median_s"], rel=0.01)
  # The chunk's memory from XLA's buffer assignment: its peak holds the smoke preset's replay
  # buffer (transitions of 4 + 4 + 2 + 3 floats on the point task); the temporaries are less.
  from hyperjax.config import make_config
  buffer_gb = make_config("smoke", env="point").buffer_size * 13 * 4 / 2**30
  assert buffer_gb < out["chunk_peak_gb"] < 1.0
  assert 0 < out["chunk_temp_gb"] < out["chunk_peak_gb"]
  bad = _run("compile_probe.py", "--preset", "smoke", "--batch", "1", timeout=120)
  assert bad.returncode != 0   # no abbreviations: --batch is not --batch-size
  assert bad.stderr.strip().splitlines()[-1] == (
      "compile_probe.py: error: unrecognized arguments: --batch 1")
  # Its own messages end the process with them (SystemExit): checked in this process, without the
  # ~3 s of CPU that starting another costs.
  with pytest.raises(SystemExit) as invalid:
    _experiment_module("compile_probe").main(["--preset", "smoke", "--batch-size", "0"])
  assert str(invalid.value) == "compile_probe.py: batch_size must be positive, got 0"


@pytest.mark.tools
def test_compile_probe_lower_only_times_each_of_the_four_programs():
  proc = _run("compile_probe.py", "--preset", "smoke", "--env", "point", "--lower-only",
              timeout=120)
  assert proc.returncode == 0, proc.stderr[-2000:]
  out = json.loads(proc.stdout.strip().splitlines()[-1])
  assert list(out["lower_program_s"]) == ["chunk", "init", "warmup", "evaluate"]
  assert abs(sum(out["lower_program_s"].values()) - out["lower_s"]) < 0.05
  assert "compile_s" not in out


def test_episode_ends_names_the_side_of_the_healthy_range_and_summarises():
  ee = _experiment_module("episode_ends")
  assert ee.cause(0.11, True, (0.2, 1.0)) == "below"
  assert ee.cause(1.02, True, (0.2, 1.0)) == "above"
  assert ee.cause(0.11, False, (0.2, 1.0)) is None   # ran to its time limit
  rows = [dict(length=1000, ret=2500.0, ended=False, cause=None),
          dict(length=20, ret=40.0, ended=True, cause="below"),
          dict(length=300, ret=900.0, ended=True, cause="above")]
  assert ee.summary(rows) == dict(episodes=3, mean_return=1146.6666666666667, mean_length=440.0,
                                  full_length=1, mean_return_full=2500.0, below=1, above=1)


@pytest.fixture(scope="module")
def point_llp(tmp_path_factory):
  """A smoke pretrain run on the point task (seed 0, 6,400 env steps): the run that the
  episode-ends, perturb-LLP and critic-gradients tests read (none of them writes into it)."""
  from hyperjax.cli import main
  run = str(tmp_path_factory.mktemp("point_llp") / "pre")
  assert main(["pretrain", "--preset", "smoke", "--env", "point", "--steps", "6400", "--out",
               run, "--quiet"]) == 0
  return run


@pytest.mark.tools
def test_episode_ends_on_a_point_run_and_its_errors(point_llp):
  run = point_llp
  ee = _experiment_module("episode_ends")
  rows = ee.episode_ends(str(run), 3)
  # the point mass never terminates: every episode runs the smoke preset's 100 steps
  assert [(r["length"], r["ended"]) for r in rows] == [(100, False)] * 3
  assert "cause" not in rows[0] and len({round(r["ret"], 3) for r in rows}) == 3
  proc = _run("episode_ends.py", str(run), "--seed-index", "1", timeout=120)
  assert proc.returncode != 0
  assert proc.stderr.strip().splitlines()[-1] == (
      "episode_ends.py: --seed-index 1 is out of range: the run has 1 seed(s), indices 0..0")


@pytest.mark.tools
def test_eval_programs_scores_the_llp_alike_in_a_check_and_a_row_on_the_point_task(point_llp,
                                                                                  tmp_path):
  """experiments/eval_programs.py puts the LLP into the trainer's programs: repeat 0's check is
  the run's own final evaluation (the same init key, so the same eval states), and on the CPU's
  point task the row of the staggered chunks (4 groups) scores the LLP to the same digits."""
  ep = _experiment_module("eval_programs")
  rows = ep.score(point_llp, repeats=2, eval_every=800, log=lambda *_: None)["default"]
  final = float(open(os.path.join(point_llp, "metrics.csv")).read().splitlines()[-1]
                .split(",")[4])
  assert rows[0]["check"] == pytest.approx(final, abs=1e-3)
  for r in rows:
    assert r["row"] == pytest.approx(r["check"], abs=1e-3)
  assert abs(rows[0]["check"] - rows[1]["check"]) > 0.1   # other initial states
  # float32 dots in the policy only: the CPU has no TF32, so the same scores; the policy's dots
  # (acting, the actor's loss) HIGHEST, the critics' DEFAULT. The `env` scope (MJX's step only;
  # the point task's step has no dot) is the Stub below: its programs would compile a third time.
  dots = {}
  scoped = ep.score(point_llp, repeats=1, eval_every=800, precisions=("highest",),
                    scopes=("policy",), dots=dots, log=lambda *_: None,
                    eval_step="apart")   # the eval envs stepped apart: the same scores too
  assert list(scoped) == ["highest@policy+eval_step=apart"]
  assert scoped["highest@policy+eval_step=apart"][0]["row"] == pytest.approx(rows[0]["row"],
                                                                             abs=1e-3)
  assert scoped["highest@policy+eval_step=apart"][0]["check"] == pytest.approx(
      rows[0]["check"], abs=1e-3)
  policy_dots = dots["highest@policy+eval_step=apart"]
  assert policy_dots["evaluate"] == {"HIGHEST": 3}   # the actor's three layers
  chunk = policy_dots["chunk"]
  assert chunk["HIGHEST"] > 0 and chunk["DEFAULT"] > 0 and set(chunk) == {"HIGHEST", "DEFAULT"}
  assert [s[0] for s in ep.settings(["default", "highest"], ["all", "policy", "env"])] == [
      "default", "highest", "highest@policy", "highest@env"]
  assert ep.settings(["default"], ["policy", "env"]) == [("default", "default", "all")]

  class Stub:   # an env whose step is one dot: StepUnder traces only it at the precision
    action_size = 2

    def step(self, state, action):
      return state @ action

  env = ep.StepUnder(Stub(), "highest")
  policy = object()   # the env scope wraps the env's step and leaves the policy as it is
  assert ep.scoped(Stub(), policy, "highest", "env")[1] is policy
  assert isinstance(ep.scoped(Stub(), policy, "highest", "env")[0], ep.StepUnder)
  text = jax.jit(env.step).lower(jnp.ones((2, 2)), jnp.ones((2,))).as_text()
  assert env.action_size == 2 and ep.dot_precisions(text) == {"HIGHEST": 1}
  assert ep.dot_precisions(jax.jit(Stub().step).lower(jnp.ones((2, 2)), jnp.ones((2,)))
                           .as_text()) == {"DEFAULT": 1}
  assert ep.dot_precisions("stablehlo.dot_general %a, %b, contracting_dims = [1] x [0]\n"
                           "%2 = stablehlo.dot_general %a, %b, precision = [HIGH, HIGH]\n") == {
      "HIGH": 1, "unset": 1}
  s = ep.summary([dict(check=3.0, row=1.0), dict(check=2.0, row=2.0), dict(check=1.0, row=2.0)])
  assert (s["above"], s["below"], s["equal"], s["mean_diff"]) == (1, 1, 1, pytest.approx(1 / 3))
  assert s["check_s"] is None and s["chunk_s"] is None   # rows without times
  assert all(r["check_s"] > 0 and r["chunk_s"] > 0 for r in rows)
  timed = ep.summary([dict(check=1.0, row=1.0, check_s=t, chunk_s=2 * t) for t in (3.0, 1.0, 2.0)])
  assert (timed["check_s"], timed["chunk_s"]) == (2.0, 4.0)   # medians
  for argv, message in [
      ([point_llp, "--precisions", "default,fast"],
       "unknown precision 'fast': expected one of " + ", ".join(ep.PRECISIONS)),
      ([point_llp, "--repeats", "0"], "--repeats must be positive, got 0"),
      ([point_llp, "--scopes", "policy,nope"],
       "unknown scope 'nope': expected one of all, policy, env"),
      ([point_llp, "--scopes", " , "], "--scopes is empty: name one or more of all, policy, env"),
      ([point_llp, "--seed-index", "1"],
       "--seed-index 1 is out of range: the run has 1 seed(s), indices 0..0"),
      ([str(tmp_path), "--eval-envs", "-1"], f"{tmp_path} is not a run directory (no config.json)"),
      ([point_llp, "--eval-envs", "0"], "num_eval_envs must be positive, got 0"),
      ([point_llp, "--eval-step", "split"],
       "unknown eval_step 'split': expected one of shared, apart")]:
    with pytest.raises(SystemExit) as e:
      ep.main(argv)
    assert str(e.value) == f"eval_programs.py: {message}", argv


@pytest.mark.tools
def test_gpu_tune_tiny_runs_variants_then_combines_the_ones_above_the_reference(tmp_path):
  """experiments/gpu_tune.sh at CPU scale: a table row per variant, and COMBINE's pick (the base
  never counts; REF below every run keeps them all) with the flags it ran. EXTRA's --seeds wins
  over the script's own --seeds 1 (it came last until the sixteenth session, and a GPU call
  meant for 4 seeds ran one). COMPILE_CACHE names the session's compilation cache: the three
  runs train the same program (gamma is traced), which then compiles once."""
  env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONWARNINGS="ignore", TINY="1", CAP="3",
             OUT=str(tmp_path / "out"), VARIANTS="A-base F-gamma97", COMBINE="1", REF="-1e9",
             EXTRA="--seeds 2", COMPILE_CACHE=os.environ["JAX_COMPILATION_CACHE_DIR"],
             PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
  work = tmp_path / "work"
  work.mkdir()
  os.symlink(os.path.join(REPO, "hyperjax"), work / "hyperjax")
  script = os.path.join(REPO, "experiments", "gpu_tune.sh")
  proc = subprocess.run(["bash", script], cwd=work, env=env, capture_output=True, text=True,
                        timeout=300)
  assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
  assert "COMBINE: F-gamma97" in proc.stdout
  assert proc.stdout.count("[pretrain] 2 run(s) in one program") == 3
  assert (tmp_path / "out" / "tune-combo-flags.txt").read_text().split() == [
      "Z-combo", "flags:", "--gamma", "0.97", "--critic-v-min", "-500", "--critic-v-max", "500"]
  table, per_seed = (tmp_path / "out" / "tune.md").read_text().split("\n\n")
  table = table.splitlines()
  assert [row.split("|")[1].strip() for row in table[2:]] == ["A-base", "F-gamma97", "Z-combo"]
  assert all("not run" not in row for row in table)
  # Two seeds each: a row per variant and seed after the table of their means.
  assert [row.split("|")[1:3] for row in per_seed.splitlines()[2:]] == [
      [f" {v} ", f" {seed} "] for v in ("A-base", "F-gamma97", "Z-combo") for seed in (0, 1)]
  # Each run's config beside its log, with the versions it ran on.
  config = json.loads((tmp_path / "out" / "config-F-gamma97.json").read_text())
  assert config["config"]["gamma"] == 0.97 and config["environment"]["backend"] == "cpu"
  assert config["environment"]["jax"] == jax.__version__
  bad = subprocess.run(["bash", script], cwd=work, env=dict(env, VARIANTS="Q-nope"),
                       capture_output=True, text=True, timeout=60)
  assert bad.returncode == 2 and bad.stderr.strip() == "unknown variant Q-nope"


def test_gpu_tune_table_says_where_each_seed_of_a_vmapped_run_passed(tmp_path):
  """With several seeds in a run, gpu_tune.sh's table gives their mean, which can pass a target
  that one seed has not: a second table says where each seed passed. The sixteenth GPU
  session's 4-seed run (finals 1,814, 1,756, 1,902 and 1,889; mean 1,840; episode lengths
  907.2, 875.8, 937.8 and 1000, mean 930) against 1,800, read back with REUSE=1 so nothing
  trains."""
  docs = os.path.join(REPO, "docs", "gpu-2026-12-14-s16")
  run = tmp_path / "runs" / "tune-A-base"
  run.mkdir(parents=True)
  (run / "metrics.csv").write_text(open(os.path.join(docs, "call6-metrics.csv")).read())
  (tmp_path / "runs" / "tune-A-base.log").write_text(
      "[pretrain] chunk 4/4  1319k steps/s\n[pretrain] wrote ...; wall 83.6s (compile 31.6s)\n")
  env = dict(os.environ, OUT=str(tmp_path / "out"), VARIANTS="A-base", REUSE="1",
             TARGET="1800",
             PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
  proc = subprocess.run(["bash", os.path.join(REPO, "experiments", "gpu_tune.sh")],
                        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
  assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
  lines = (tmp_path / "out" / "tune.md").read_text().splitlines()
  assert lines[2] == ("| A-base | 16,596,992 | 1840 | 1840 | 930 | 1319k | 31.6 | 83.6 | "
                      "83.6 (16,596,992) |")
  assert lines[3] == ""
  assert lines[4].startswith("| variant | seed | final eval return | best eval return | "
                             "first eval >= 1800")
  assert lines[6:] == ["| A-base | 0 | 1814 | 1814 | 83.6 (16,596,992) |",
                       "| A-base | 1 | 1756 | 1756 | - |",
                       "| A-base | 2 | 1902 | 1902 | 83.6 (16,596,992) |",
                       "| A-base | 3 | 1889 | 1889 | 83.6 (16,596,992) |"]


@pytest.mark.tools
def test_gpu_session_stage_3_runs_only_the_brax_trainer_asked_for(tmp_path):
  """experiments/gpu_session.sh 3 at CPU scale with BRAX=ppo: Brax's PPO alone, with no SAC cap
  to give (a cap of 0 for the one not run used to fail the whole call), next to ours taken from
  a finished run directory (the eighth GPU session's 6,000 run, as the GPU calls carry it)."""
  work, run = tmp_path / "work", tmp_path / "z-run"
  work.mkdir()
  run.mkdir()
  for name in ("hyperjax", "experiments"):
    os.symlink(os.path.join(REPO, name), work / name)
  docs = os.path.join(REPO, "docs", "gpu-2026-12-13-s8")
  (run / "config.json").write_text(open(os.path.join(docs, "config-Z-c51-g99.json")).read())
  (run / "metrics.csv").write_text(open(os.path.join(docs, "metrics-Z-c51-g99.csv")).read())
  env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONWARNINGS="ignore", TINY="1", ZEROSHOT="0",
             BRAX="ppo", PPO_CAP="20", SAC_CAP="0", OURS_RUN=str(run), OUT=str(tmp_path / "out"),
             BRAX_STEPS="ppo:4096",
             PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
  proc = subprocess.run(["bash", os.path.join("experiments", "gpu_session.sh"), "3"], cwd=work,
                        env=env, capture_output=True, text=True, timeout=300)
  assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
  results = json.loads((tmp_path / "out" / "bench" / "bench.json").read_text())
  assert "brax_ppo" in results and "brax_sac" not in results
  assert results["brax_ppo"]["curve"], "PPO's eval points"
  # BRAX_STEPS reaches bench.py: twice the tiny budget (2048), twice the evaluations (2).
  params = results["brax_ppo"]["params"]
  assert (params["num_timesteps"], params["num_evals"]) == (4096, 4)
  assert "brax ppo eval: 0 env steps" in proc.stdout
  # Ours from the run directory: its first eval at or above the tiny threshold (100).
  assert results["ours"]["reached"]["env_steps"] == 4300800


def test_gpu_session_stage_2_passes_the_directions_asked_for(tmp_path):
  """experiments/gpu_session.sh 2 hands DIRS to `hyperjax transfer` (all four by default), with
  the methods, seeds and time limit: a `python` on PATH that records its arguments stands in."""
  fake = tmp_path / "bin"
  fake.mkdir()
  (fake / "python").write_text('#!/bin/sh\necho "$*" >> "$ARGS_LOG"\n')
  (fake / "python").chmod(0o755)

  def transfer_args(**extra):
    log = tmp_path / f"args-{len(extra)}.log"
    env = dict(os.environ, OUT=str(tmp_path / "out"), ARGS_LOG=str(log), LLP_TGZ="none.tgz",
               METHODS="hlp,finetune", SEEDS="10", TCAP="290",
               PATH=str(fake) + os.pathsep + os.environ.get("PATH", ""), **extra)
    proc = subprocess.run(["bash", os.path.join(REPO, "experiments", "gpu_session.sh"), "2"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    calls = [c.split() for c in log.read_text().splitlines() if "hyperjax transfer" in c]
    assert len(calls) == 1, log.read_text()
    return calls[0]

  args = transfer_args()
  assert "--dir=all" in args and args[args.index("--method") + 1] == "hlp,finetune"
  assert args[args.index("--seeds") + 1] == "10" and args[args.index("--time-limit") + 1] == "290"
  assert "--dir=-x,-y" in transfer_args(DIRS="-x,-y")


@pytest.mark.tools
def test_xla_probe_tiny_one_row_per_setting_and_seed_count_and_failures_shown(tmp_path):
  """experiments/xla_probe.sh at CPU scale: a fresh process per XLA_FLAGS setting (a setting
  XLA rejects becomes a "failed" row, not a crash), then the extra seed counts with the first,
  then the VARIANTS (config overrides, with extra XLA flags after "|")."""
  # Each setting replaces XLA_FLAGS, so the settings keep conftest's fast-compile flags (and the
  # first, being exactly them, can find the smoke programs in the session's compilation cache).
  fast = os.environ["XLA_FLAGS"]
  env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONWARNINGS="ignore", TINY="1",
             OUT=str(tmp_path / "out"), SEEDS="1 2",
             PROBE="--preset smoke --env point --chunks 1",
             SETTINGS=f"{fast}\n{fast} --xla_no_such_flag=1",
             VARIANTS="--env-overlap stream | --xla_cpu_use_thunk_runtime=true",
             PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
  proc = subprocess.run(["bash", os.path.join(REPO, "experiments", "xla_probe.sh")],
                        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=400)
  assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
  rows = [r.split("|")[1:-1] for r in
          (tmp_path / "out" / "xla_probe.md").read_text().splitlines()[2:]]
  assert len(rows) == 4, rows
  assert rows[0][0].strip() == f"`{fast}`" and rows[0][1].strip() == "env=point"
  assert rows[0][2].strip() == "1" and rows[0][6].strip() == "1.00x"
  assert rows[1][0].strip().startswith("failed:") and "xla_no_such_flag" in rows[1][0]
  assert rows[2][0].strip() == f"`{fast}`" and rows[2][2].strip() == "2"
  assert rows[3][0].strip() == f"`{fast}  --xla_cpu_use_thunk_runtime=true`"
  assert rows[3][1].strip() == "env=point env_overlap=stream" and rows[3][2].strip() == "1"
  probes = [json.loads(line) for line in (tmp_path / "out" / "xla_probe.jsonl").read_text()
            .splitlines() if line.startswith("{")]
  assert [p["seeds"] for p in probes] == [1, 2, 1]
  # smoke: a chunk is 3,200 env steps per seed
  assert probes[1]["env_steps_per_s"] == pytest.approx(2 * 3200 / probes[1]["chunk_median_s"],
                                                       rel=0.01)


def test_xla_probe_names_the_unknown_flag_and_refuses_a_literal_backslash_n(tmp_path):
  """On the GPU, XLA follows its "Unknown flag" line with its whole flag list: the failed row
  names the flag, not the list's last line (as in the twenty-first GPU session). A literal \\n
  in SETTINGS (one setting, not two) is refused before anything runs, the last log kept."""
  fake = tmp_path / "bin" / "python"
  fake.parent.mkdir()
  fake.write_text(
      "#!/bin/sh\n"
      f'if [ "$1" = - ]; then exec "{sys.executable}" "$@"; fi\n'
      'if [ "$1" = -c ]; then echo --flag0; exit 0; fi\n'
      'echo "F1215 08:00:00.0 1 parse_flags_from_env.cc:234] Unknown flag in XLA_FLAGS: '
      '$XLA_FLAGS" >&2\n'
      'printf "\\t--xla_dump_gpu_executable=false\\tbool\\tDump the executables\\n" >&2\n'
      "exit 1\n")
  fake.chmod(0o755)
  out = tmp_path / "out"
  out.mkdir()
  (out / "xla_probe.jsonl").write_text("earlier\n")
  script = os.path.join(REPO, "experiments", "xla_probe.sh")

  def probe(settings):
    env = dict(os.environ, OUT=str(out), SETTINGS=settings,
               PATH=str(fake.parent) + os.pathsep + os.environ.get("PATH", ""))
    return subprocess.run(["bash", script], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=60)

  proc = probe("--flag0\\n--flag0 --xla_autotune=0")
  assert proc.returncode == 2 and proc.stdout == ""
  assert proc.stderr.strip().splitlines() == [
      "xla_probe.sh: SETTINGS or VARIANTS holds a literal \\n; separate settings by real newlines"]
  assert (out / "xla_probe.jsonl").read_text() == "earlier\n"
  proc = probe("--flag0 --xla_no_such_flag=1")
  assert proc.returncode == 0, proc.stderr
  assert (out / "xla_probe.jsonl").read_text() == \
      "Unknown flag in XLA_FLAGS: --flag0 --xla_no_such_flag=1\n"
  row = (out / "xla_probe.md").read_text().splitlines()[2]
  assert row.startswith("| failed: Unknown flag in XLA_FLAGS: --flag0 --xla_no_such_flag=1 |")


def test_trace_summary_busy_time_scopes_and_hlo_names():
  ts = _experiment_module("trace_summary")
  # Busy time is the union of the intervals: [0, 15) and [20, 25).
  events = [dict(ts=0.0, dur=10.0), dict(ts=5.0, dur=10.0), dict(ts=20.0, dur=5.0),
            dict(ts=21.0, dur=1.0)]
  assert ts.busy_time(events) == 20.0
  assert ts.scope_of("jit(chunk)/while/body/learn/while/body/transpose(jvp(critic_grad))/dot") \
      == "critic_grad"
  assert ts.scope_of("jit(chunk)/while/body/act/tanh") == "act"
  assert ts.scope_of("jit(chunk)/while/body/learn/add") == "learn"
  assert ts.scope_of("jit(chunk)/while/body/dot_general") == "other"
  hlo = """HloModule m

%fused_computation.1 (p: f32[4]) -> f32[4] {
  %p = f32[4]{0} parameter(0)
  ROOT %tanh.1 = f32[4]{0} tanh(%p), metadata={op_name="jit(f)/learn/polyak/tanh"}
}

ENTRY %main (x: f32[4]) -> f32[4] {
  %x = f32[4]{0} parameter(0)
  %add.2 = f32[4]{0} add(%x, %x), metadata={op_name="jit(f)/env_step/add"}
  ROOT %fusion.1 = f32[4]{0} fusion(%add.2), kind=kLoop, calls=%fused_computation.1, metadata={stack_frame_id=3}
}
"""
  names = ts.op_names(hlo)
  assert ts.scope_of(names["add.2"]) == "env_step"
  # A fusion with no op_name of its own takes its called computation's scope.
  assert ts.scope_of(names["fusion.1"]) == "polyak"
  # Kernels inside a command buffer (a CUDA graph) are named by their kernel: fusion_1 is
  # fusion.1; a library kernel keeps its name; outside command buffers hlo_op names it.
  graphed = dict(name="fusion_1", args=dict(hlo_op="command_buffer_7"))
  assert ts._instruction(graphed, names) == "fusion.1"
  gemm = dict(name="sm90_xmma_gemm_f32f32", args=dict(hlo_op="command_buffer_7"))
  assert ts._instruction(gemm, names) == "sm90_xmma_gemm_f32f32"
  assert ts._instruction(dict(name="k", args=dict(hlo_op="add.2")), names) == "add.2"


def test_trace_summary_of_two_streams_counts_their_overlap_and_scopes_each(tmp_path):
  """Kernels on two GPU streams (env_overlap=stream): busy time is their union, concurrency the
  summed kernel time over it, and a kernel the HLO names no scope for takes the scope of the
  kernel before it on its own stream, not the other stream's."""
  import gzip
  ts = _experiment_module("trace_summary")
  hlo = """HloModule m

ENTRY %main (x: f32[4]) -> f32[4] {
  %x = f32[4]{0} parameter(0)
  %add.1 = f32[4]{0} add(%x, %x), metadata={op_name="jit(chunk)/while/body/env_step/add"}
  %mul.2 = f32[4]{0} multiply(%x, %x), metadata={op_name="jit(chunk)/while/body/learn/while/body/critic_grad/mul"}
  ROOT %sub.3 = f32[4]{0} subtract(%add.1, %mul.2)
}
"""
  meta = [dict(ph="M", name="process_name", pid=7, args=dict(name="/device:GPU:0"))]
  kernel = lambda tid, ts0, dur, op: dict(ph="X", pid=7, tid=tid, ts=ts0, dur=dur, name=op,
                                          args=dict(hlo_op=op))
  # stream 1: env_step 0-10, then an unnamed kernel 10-14; stream 2: critic_grad 2-8, then an
  # unnamed kernel 9-12 (it starts before stream 1's unnamed one, after stream 1's env_step).
  events = meta + [kernel(1, 0.0, 10.0, "add.1"), kernel(2, 2.0, 6.0, "mul.2"),
                   kernel(2, 9.0, 3.0, "sub.3"), kernel(1, 10.0, 4.0, "sub.3")]
  path = tmp_path / "t.trace.json.gz"
  with gzip.open(path, "wt") as f:
    json.dump(dict(traceEvents=events), f)
  s = ts.summarize(str(path), hlo, iterations=1)
  assert (s["span_us"], s["busy_us"], s["kernel_us"], s["streams"]) == (14.0, 14.0, 23.0, 2)
  assert s["concurrency"] == round(23.0 / 14.0, 3)
  scopes = {r["scope"]: (r["kernels"], r["us"]) for r in s["scopes"]}
  assert scopes == {"env_step": (2, 14.0), "critic_grad": (2, 9.0)}
  assert "over 2 stream(s), concurrency 1.64" in ts.table(s)


def test_trace_summary_counts_kernels_per_loop_body_from_the_hlo(tmp_path):
  ts = _experiment_module("trace_summary")
  hlo = """HloModule m

%body.1 (p: (s32[], f32[4])) -> (s32[], f32[4]) {
  %p = (s32[], f32[4]{0}) parameter(0)
  %i = s32[] get-tuple-element(%p), index=0
  %x = f32[4]{0} get-tuple-element(%p), index=1
  %one = s32[] constant(1)
  %next = s32[] add(%i, %one), metadata={op_name="jit(f)/while/body/add"}
  %g = f32[4]{0} multiply(%x, %x), metadata={op_name="jit(f)/while/body/critic_grad/mul"}
  %g2 = f32[4]{0} negate(%g)
  %a = f32[4]{0} add(%g2, %x), metadata={op_name="jit(f)/while/body/critic_adam/add"}
  ROOT %t = (s32[], f32[4]{0}) tuple(%next, %a)
}

%cond.1 (p: (s32[], f32[4])) -> pred[] {
  %p = (s32[], f32[4]{0}) parameter(0)
  %i = s32[] get-tuple-element(%p), index=0
  %n = s32[] constant(8)
  ROOT %lt = pred[] compare(%i, %n), direction=LT
}

ENTRY %main (x: f32[4]) -> f32[4] {
  %x = f32[4]{0} parameter(0)
  %zero = s32[] constant(0)
  %init = (s32[], f32[4]{0}) tuple(%zero, %x)
  %w = (s32[], f32[4]{0}) while(%init), condition=%cond.1, body=%body.1, backend_config={"known_trip_count":{"n":"8"}}
  ROOT %out = f32[4]{0} get-tuple-element(%w), index=1
}
"""
  rows = {r["computation"]: r for r in ts.hlo_kernels(hlo)}
  assert rows["main"]["kernels"] == 0 and rows["main"]["loop"] is None
  body = rows["body.1"]
  assert (body["loop"], body["trips"], body["kernels"]) == ("w", 8, 4)
  # negate has no metadata: counted with the instruction before it (critic_grad).
  assert body["scopes"] == {"critic_grad": 2, "other": 1, "critic_adam": 1}
  (tmp_path / "chunk.hlo.txt").write_text(hlo)
  proc = _run("trace_summary.py", str(tmp_path), "--hlo-only", timeout=60)
  assert proc.returncode == 0, proc.stderr
  assert "| body.1 | w | 8 | 4 |" in proc.stdout


@pytest.mark.tools
def test_compile_probe_trace_sums_scopes_and_its_compile_cache_serves_the_next(tmp_path):
  """--trace DIR profiles one more chunk and sums its kernels by named scope. --compile-cache DIR
  (given to the same probe, to compile once for both tests): the first probe stores its compiled
  programs there (the chunk among them) and the second, with the same DIR and config, finds
  them: the same entries, none new (its compile time is a warm compile's; no timing is
  asserted), and the same numbers after the same two chunks. A file for DIR: one line."""
  cache = tmp_path / "cache"
  proc = _run("compile_probe.py", "--preset", "smoke", "--env", "point", "--chunks", "1",
              "--compile-cache", str(cache), "--trace", str(tmp_path / "trace"), timeout=240)
  assert proc.returncode == 0, proc.stderr[-2000:]
  first, entries = json.loads(proc.stdout.strip().splitlines()[-1]), sorted(os.listdir(cache))
  warm = _run("compile_probe.py", "--preset", "smoke", "--env", "point", "--chunks", "2",
              "--compile-cache", str(cache), timeout=180)
  assert warm.returncode == 0, warm.stderr[-2000:]
  second, again = json.loads(warm.stdout.strip().splitlines()[-1]), sorted(os.listdir(cache))
  assert first["compile_cache"] == second["compile_cache"] == str(cache)
  assert any(e.startswith("jit_one_chunk-") for e in entries) and again == entries
  assert first["eval_return"] == second["eval_return"]   # the same program, the same numbers
  (tmp_path / "file").write_text("x")
  probe = _experiment_module("compile_probe")   # its own errors: SystemExit, in this process
  with pytest.raises(SystemExit) as bad:
    probe.main(["--preset", "smoke", "--compile-cache", str(tmp_path / "file")])
  assert str(bad.value) == (
      f"compile_probe.py: --compile-cache {tmp_path / 'file'} exists and is not a directory")
  summary = json.loads((tmp_path / "trace" / "summary.json").read_text())
  assert summary["iterations"] == 100 and summary["kernels"] > 0
  assert 0 < summary["busy_us"] <= summary["span_us"]
  scopes = {r["scope"]: r for r in summary["scopes"]}
  # The smoke preset's learner (2 updates per step) outweighs the point env's step on the CPU,
  # and every scope of the update shows up.
  for name in ("env_step", "sample", "critic_grad", "critic_adam", "actor_grad", "polyak"):
    assert scopes[name]["kernels"] > 0, name
  assert scopes["critic_grad"]["us"] > scopes["env_step"]["us"]
  assert sum(r["us"] for r in summary["scopes"]) >= summary["busy_us"] * 0.99
  assert "| scope | kernels / iter |" in proc.stderr
  again = _run("trace_summary.py", str(tmp_path / "trace"), "--iterations", "100", timeout=120)
  assert again.returncode == 0 and "| critic_grad |" in again.stdout
  with pytest.raises(SystemExit) as long_chunk:
    probe.main(["--preset", "smoke", "--env", "point", "--eval-every", "32000", "--trace",
                str(tmp_path / "t2")])
  assert not (tmp_path / "t2").exists()
  assert str(long_chunk.value).startswith(
      "compile_probe.py: --trace profiles one chunk, and this one has 1000 iterations")
  missing = _run("trace_summary.py", str(tmp_path / "nothing"), timeout=60)
  assert missing.returncode != 0
  assert missing.stderr.strip().splitlines()[-1].startswith("trace_summary.py: no perfetto_trace")


def test_perturb_llp_moves_by_the_given_sizes_with_or_without_the_signs():
  pl = _experiment_module("perturb_llp")
  x = [np.array([1.0, -2.0, 3.0], np.float32), np.array([[0.5], [0.0]], np.float32)]
  m = [np.array([0.1, -0.2, 0.0], np.float32), np.array([[-1.0], [2.0]], np.float32)]
  keys = jax.random.split(jax.random.PRNGKey(0), 2)
  out = pl.moved_params(x, m, [0.0, 0.5, 2.0], [True, True, False], keys)
  for leaf, xi, mi in zip(out, x, m):
    assert leaf.shape == (3,) + xi.shape
    np.testing.assert_array_equal(leaf[0], xi)                      # size 0: the LLP itself
    np.testing.assert_allclose(np.abs(leaf[1] - xi), 0.5 * np.abs(mi), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(leaf[2], xi + 2.0 * mi, rtol=1e-6)   # the move's own signs
  signs = np.sign(np.asarray(out[1][1] - x[1]))
  assert set(signs.ravel()) == {-1.0, 1.0}                          # both signs were drawn
  done = np.array([[0, 0, 1, 0, 0], [0, 0, 0, 0, 0]])
  rows = pl.summarise(np.ones((2, 5)), done, ["a"], 2, 5)
  assert rows == [dict(move="a", returns=[3.0, 5.0], lengths=[3, 5])]
  gaps = np.array([[1.0, 2.0, 3.0, 100.0, 100.0], [1.0, 1.0, 1.0, 1.0, 6.0]])
  rows = pl.summarise(np.ones((2, 5)), done, ["a"], 2, 5, gaps)   # the steps up to the end only
  assert rows == [dict(move="a", returns=[3.0, 5.0], lengths=[3, 5], gaps=[2.0, 2.0])]


@pytest.mark.tools
def test_perturb_llp_on_a_point_run_and_its_errors(point_llp, tmp_path, capsys):
  from hyperjax.cli import main
  run, fine = point_llp, str(tmp_path / "fine")
  assert main(["transfer", "--preset", "smoke", "--llp", run, "--dir", "+x", "--method",
               "finetune", "--steps", "6400", "--out", fine, "--quiet"]) == 0
  other = str(tmp_path / "other")   # another LLP (seed 1), which `fine` did not start from
  assert main(["pretrain", "--preset", "smoke", "--env", "point", "--steps", "6400", "--seed", "1",
               "--out", other, "--quiet"]) == 0
  pl = _experiment_module("perturb_llp")
  capsys.readouterr()
  assert pl.main(["--run", run, "--against", fine, "--scales", "0,1", "--draws", "2",
                  "--steps", "30"]) == 0
  lines = capsys.readouterr().out.splitlines()
  cells = {ln.split(" | ")[0][2:]: ln.split(" | ")[1:] for ln in lines if ln.startswith("| 0")
           or ln.startswith("| 1")}
  table = {move: row[0] for move, row in cells.items()}
  # the action gap: none for no move, some for the trained actor's whole move
  assert cells["0 D"][2] == cells["0 abs(D) random sign"][2] == "0.000 [0.000] |"
  assert float(cells["1 D"][2].split()[0]) > 0
  # no move gives the LLP's returns whatever the signs; the whole move, the trained actor's
  assert table["0 D"] == table["0 abs(D) random sign"]
  assert table["1 D"] != table["0 D"]
  from hyperjax.render import load_run_policy, rollout
  ft = load_run_policy(fine, method="finetune", direction="+x")
  pre = load_run_policy(run, direction="+x")
  n_keys = len(jax.tree.leaves(pre.params)) + 1   # the script's: one per leaf, then the states
  keys = jax.random.split(jax.random.split(jax.random.PRNGKey(0), n_keys)[-1], 2)
  rets = [rollout(pre.cfg, pre.env, ft.policy, ft.params, pre.frozen, pre.obs_stats, 30, "+x",
                  k).ret for k in keys]
  assert table["1 D"].startswith(f"{np.mean(rets):,.0f} [{min(rets):,.0f}, {max(rets):,.0f}]")
  for argv, message in [
      (["--run", run, "--deltas", "1,x"],
       "--deltas and --scales must be comma lists of numbers, got '1,x'"),
      (["--run", run, "--deltas", "-1"],
       "--draws must be positive and every delta (or scale) finite and >= 0"),
      (["--run", fine], f"{fine} is not a pretrain run"),
      (["--run", run, "--against", run],
       f"{run} is a pretrain run: --method applies to transfer runs only"),
      (["--run", run, "--steps", "0"], "--steps must be positive, got 0"),
      (["--run", other, "--against", fine], f"{fine}'s finetune actor did not start from "
       f"{other}'s LLP (seed index 0)")]:
    with pytest.raises(SystemExit):
      pl.main(argv)
    assert capsys.readouterr().err.strip().splitlines()[-1] == f"perturb_llp.py: error: {message}"


@pytest.mark.parametrize("atoms", [0, 11])   # a scalar critic, and C51's mean over the atoms
def test_critic_gradients_cosine_and_action_gradients_against_finite_differences(atoms):
  from hyperjax import networks
  from hyperjax.config import Config
  from hyperjax.ddpg import make_q_values
  cg = _experiment_module("critic_gradients")
  a = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 0.0]], np.float32)
  b = np.array([[2.0, 0.0], [-1.0, 1.0], [1.0, 0.0]], np.float32)
  np.testing.assert_allclose(cg.cosine(a, b), [1.0, 0.0, 0.0], atol=1e-7)   # a zero row: 0
  q_values = make_q_values(Config(critic_atoms=atoms, critic_v_min=-10.0, critic_v_max=10.0))
  critic = networks.critic_init(jax.random.PRNGKey(1), 3, 2, (8,), False, num_atoms=atoms)
  obs = jax.random.normal(jax.random.PRNGKey(2), (4, 3))
  act = jax.random.uniform(jax.random.PRNGKey(3), (4, 2), minval=-1, maxval=1)
  grads = np.asarray(cg.action_gradients(q_values, critic, obs, act))
  assert grads.shape == (2, 4, 2)
  eps = 1e-3
  for j in range(2):
    for d in range(2):
      step = np.zeros(2, np.float32)
      step[d] = eps
      up = q_values(critic, obs, act + step)[j]
      down = q_values(critic, obs, act - step)[j]
      np.testing.assert_allclose(grads[j, :, d], (up - down) / (2 * eps), rtol=2e-2, atol=1e-3)
  assert not np.allclose(grads[0], grads[1])   # each critic its own gradient


@pytest.mark.tools
def test_critic_gradients_on_a_point_run_and_its_errors(point_llp, tmp_path, capsys):
  from hyperjax.cli import main
  run, fine = point_llp, str(tmp_path / "fine")
  assert main(["transfer", "--preset", "smoke", "--llp", run, "--dir", "+x", "--method",
               "finetune", "--steps", "9600", "--critic-warmup-steps", "3200", "--out", fine,
               "--quiet"]) == 0
  cg = _experiment_module("critic_gradients")
  capsys.readouterr()
  assert cg.main(["--llp", run, "--moved", fine, "--states", "64", "--truth", "24", "--horizon",
                  "20", "--truth-step", "1e-3", "--truth-noise", "0.1", "--truth-draws", "2",
                  "--truth-out", str(tmp_path / "truth.npz"), "--", "--preset", "smoke",
                  "--steps", "9600",
                  "--critic-warmup-steps", "3200", "--out", str(tmp_path / "cg")]) == 0
  out = capsys.readouterr().out
  rows = dict(ln.split(" | ")[:2] for ln in out.splitlines() if ln.startswith("| ")
              and not ln.startswith("| run"))
  rows = {k[2:]: v.rstrip(" |") for k, v in rows.items()}
  assert rows["states (from the buffer's rows)"] == "64"
  cos = [float(x) for x in rows["cos(dQ1/da, dQ2/da): mean, median, 10th pct"].split(", ")]
  assert all(-1.0 <= c <= 1.0 for c in cos) and cos[2] <= cos[1]
  # the same program as `fine` up to its end: the moved actor is this run's own, so its change
  # from the LLP and what these critics make of it are this run's first actor updates
  assert float(rows["action change of --moved: RMS per dim"]) > 0
  kept = rows["truth: states kept (of drawn), their episode steps, horizon"]
  assert kept.endswith("(of 24), [50, 950), 20") and 0 < int(kept.split()[0]) <= 24
  # a small step along the critics' gradient raises their Q at every state, one against lowers it
  gains = {}
  for way in ("along", "against"):
    cell = rows[f"truth: a step {way} dQ/da (RMS 0.001 per dim), then the LLP: gain over the "
                "LLP's action"]
    gains[way] = cell.split(", ")[0]
  assert gains["along"].startswith("critics +") and gains["along"].endswith("(1.00)")
  assert rows["truth: after the first action"] == "the LLP with noise of std 0.1, 2 draws"
  saved = np.load(tmp_path / "truth.npz")
  n = int(kept.split()[0])
  assert list(saved["names"]) == ["llp", "along", "against", "random", "moved1", "moved10",
                                  "moved20"]
  assert saved["critics"].shape == saved["rollouts"].shape == saved["steps"].shape == (7, n)
  assert list(saved["k"]) == [0, 0, 0, 0, 1, 10, 20] and saved["episode_step"].shape == (n,)
  assert (float(saved["noise"]), int(saved["draws"])) == (0.1, 2)
  level = rows["truth: Q^LLP by rollout at the LLP's action: mean; critics minus it: mean, RMS"]
  assert level.startswith(f"{saved['rollouts'][0].mean():.1f}; "
                          f"{(saved['critics'][0] - saved['rollouts'][0]).mean():+.1f}, ")
  assert gains["against"].startswith("critics -") and gains["against"].endswith("(0.00)")
  assert "truth: the moved actor for 20 steps, then the LLP: rollouts' gain, share > 0, share " \
         "falling" in rows
  for argv, message in [
      (["--llp", run, "--states", "0"], "--states must be positive, got 0"),
      (["--llp", run, "--truth", "-1"],
       "--truth must be >= 0 and --horizon positive, got -1 and 300"),
      (["--llp", run, "--horizon", "0"],
       "--truth must be >= 0 and --horizon positive, got 0 and 0"),
      (["--llp", run, "--truth-t-min", "9", "--truth-t-max", "9"],
       "--truth-t-min and --truth-t-max must satisfy 0 <= min < max, got 9 and 9"),
      (["--llp", run, "--truth-step", "nan"], "--truth-step must be finite and positive, got nan"),
      (["--llp", run, "--truth-draws", "0"], "--truth-noise must be finite and >= 0 and "
       "--truth-draws positive, got 0.0 and 0"),
      (["--llp", run, "--", "--method", "hlp"],
       "--method, --dir and --seeds are this script's (finetune, --dir, one seed)"),
      (["--llp", run, "--moved", str(tmp_path / "nope"), "--", "--preset", "smoke", "--steps",
        "9600", "--critic-warmup-steps", "3200", "--out", str(tmp_path / "cg-bad")],
       f"{tmp_path / 'nope'} is not a run directory (no config.json)")]:
    with pytest.raises(SystemExit):
      cg.main(argv)
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        f"critic_gradients.py: error: {message}")
  assert not os.path.exists(tmp_path / "cg-bad")   # a bad --moved fails before the run


class _CountEnv:
  """A counter env for critic_gradients' rollouts: obs ``[t, task]``, reward ``action[0]``, a
  terminal step once t reaches ``fall_at`` (never when None)."""

  def __init__(self, fall_at=None):
    self.fall_at = fall_at

  def reset(self, rng, task):
    from brax.envs.base import State
    del rng
    zero = jnp.zeros((), jnp.float32)
    return State(None, jnp.stack([zero, task[0]]), zero, zero, {}, {})

  def step(self, state, action):
    t = state.obs[0] + 1.0
    done = jnp.zeros((), jnp.float32)
    if self.fall_at is not None:
      done = (t >= self.fall_at).astype(jnp.float32)
    return state.replace(obs=state.obs.at[0].set(t), reward=action[0], done=done)


def test_critic_gradients_rollouts_and_states_by_hand():
  cg = _experiment_module("critic_gradients")
  llp = lambda o: jnp.array([1.0, 0.0])
  moved = lambda o: jnp.array([2.0, 0.0])
  start = _CountEnv().reset(None, jnp.array([0.0]))
  first = jnp.array([5.0, 0.0])
  for fall_at, k, want_ret, want_steps in [
      (None, 0, 5 + 0.5 + 0.25 + 0.125, 4),         # first, then the LLP
      (None, 2, 5 + 0.5 * 2 + 0.25 + 0.125, 4),     # first, one moved step, the LLP
      (None, 4, 5 + 0.5 * 2 + 0.25 * 2 + 0.125 * 2, 4),
      (2, 4, 5 + 0.5 * 2, 2)]:                      # a fall at the second step: nothing after
    ret, steps = cg.branch_returns(_CountEnv(fall_at), llp, moved, 0.5, 4)(
        start, first, k, jax.random.PRNGKey(0))
    assert (float(ret), float(steps)) == (want_ret, want_steps)
  # with noise: the first action as given, the others noisy and clipped to the box (the LLP's
  # 1.0 can only go down), and the same key gives the same return
  noisy = cg.branch_returns(_CountEnv(), llp, moved, 0.5, 4, noise=0.3)
  rets = [float(noisy(start, first, 0, jax.random.PRNGKey(i))[0]) for i in (0, 0, 1)]
  assert rets[0] == rets[1] != rets[2]
  assert all(5.0 < r <= 5.875 for r in rets)
  zero_noise = lambda o: jnp.zeros(1)
  states, fell, stops = cg.collect_states(_CountEnv(fall_at=6), zero_noise, jnp.array([3.0]), 0.0,
                                          jax.random.PRNGKey(0), 64, 2, 10)
  stops = np.asarray(stops)
  assert 2 <= stops.min() and stops.max() < 10 and len(set(stops)) > 4
  np.testing.assert_array_equal(np.asarray(states.obs[:, 0]), stops)   # each stopped at its own t
  np.testing.assert_array_equal(np.asarray(states.obs[:, 1]), 3.0)     # the task given
  np.testing.assert_array_equal(np.asarray(fell), stops >= 6)          # terminal before its t
  row = cg.gain_row([1.0, -1.0, 2.0, 0.0], [2.0, -2.0, 4.0, 0.0])
  # standard errors: sd 1.29 (ddof 1) / 2 = 0.65, twice that for the rollouts
  assert row == "critics +0.50 +- 0.65 (0.50), rollouts +1.00 +- 1.29 (0.50), corr 1.00"


_FAKE_PYTHON = """#!/usr/bin/env bash
# A stand-in for python: answers gpu_call3.sh's config query, and for a transfer records its
# arguments and writes its run directory as the trainer would (none for the variant named in
# CUT, as a run the timeout stops before its first chunk's rows).
if [ "$1" = -c ]; then echo "--critic-dtype float32 --update-unroll 1"; exit; fi
echo "$*" >> "$CALLS"
out=$(echo "$*" | sed 's/.*--out \\([^ ]*\\).*/\\1/')
case "$out" in *"$CUT") echo "[hlp] chunk 1/4"; exit 124 ;; esac
mkdir -p "$out" && echo "{}" > "$out/config.json" && echo "method" > "$out/metrics.csv"
echo "[transfer] done"
"""


def _gpu_call3(tmp_path, **env_vars):
  """experiments/gpu_call3.sh with the fake python above and an LLP run already in runs/pre."""
  (tmp_path / "bin").mkdir()
  fake = tmp_path / "bin" / "python"
  fake.write_text(_FAKE_PYTHON)
  fake.chmod(0o755)
  (tmp_path / "runs" / "pre" / "llp").mkdir(parents=True)
  (tmp_path / "runs" / "pre" / "config.json").write_text('{"config": {}}')
  env = dict(os.environ, OUT=str(tmp_path / "out"), CALLS=str(tmp_path / "calls"), CUT="none",
             PATH=str(tmp_path / "bin") + os.pathsep + os.environ.get("PATH", ""))
  env.update(env_vars)
  return subprocess.run(["bash", os.path.join(REPO, "experiments", "gpu_call3.sh")],
                        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)


def test_gpu_call3_runs_the_variants_asked_for_with_their_options(tmp_path):
  """VARIANTS picks the variants and their order; each gets its own options and run directory;
  the tarball holds the runs that wrote rows, a run cut off before any has only its log."""
  proc = _gpu_call3(tmp_path, VARIANTS="depth3,lora,mixture,film-pre", CUT="var-lora")
  assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
  calls = (tmp_path / "calls").read_text().splitlines()
  assert len(calls) == 4
  for call, (out, opts) in zip(calls, [("depth3", "--method hlp --levels 3"),
                                       ("lora", "--method hlp --modulation lora"),
                                       ("mixture", "--method mixture"),
                                       ("film-pre", "--method hlp --modulation film-pre")]):
    assert call.startswith(f"-m hyperjax transfer --dir all {opts} --llp runs/pre --preset fast")
    assert f"--out runs/var-{out} " in call and "--steps 512000" in call
  log = (tmp_path / "out" / "variants.log").read_text()
  assert [line.split(":")[0] for line in log.splitlines() if line.startswith("variant ")] == [
      "variant depth3", "variant lora", "variant mixture", "variant film-pre"]
  assert "[hlp] chunk 1/4" in (tmp_path / "out" / "var-lora.log").read_text()
  listed = subprocess.run(["tar", "tzf", str(tmp_path / "out" / "variants.tgz")],
                          capture_output=True, text=True, check=True).stdout.split()
  assert sorted(listed) == [f"runs/var-{n}/{f}" for n in ("depth3", "film-pre", "mixture")
                            for f in ("config.json", "metrics.csv")]


def test_gpu_call3_unknown_variant_is_a_one_line_error_before_anything_runs(tmp_path):
  proc = _gpu_call3(tmp_path, VARIANTS="film,filn")
  assert proc.returncode == 2
  assert proc.stderr.strip().splitlines() == [
      "gpu_call3.sh: unknown variant 'filn' in VARIANTS "
      "(choose from film, lora, depth3, mixture, bias, full, film-pre)"]
  assert not (tmp_path / "calls").exists() and not (tmp_path / "out").exists()
