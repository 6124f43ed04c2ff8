"""The trainer on the cheap point task: it learns, seeds differ, vmap == single runs,
host-loop chunks == one call, and the chunk body is traced once.

Differently compiled programs (one fused ``train`` vs. separate jitted pieces, or vmap vs. not)
round float32 differently; training amplifies those last-bit differences (action clipping, the
min over critics, relu kinks), so equality is asserted to within ATOL on parameters and RTOL on
eval returns: a wrong key or a skipped update moves them by orders of magnitude more."""

import dataclasses
import os
import re
import types

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hyperjax import runner
from hyperjax.config import make_config
from hyperjax.ddpg import make_actor_policy
from hyperjax.envs import make_env
from hyperjax.runner import (Compiler, Programs, lower_programs, prepare, program_memory,
                             run_training, stack_hparams, unalias)
from hyperjax.train import chunk_start_steps, eval_env_steps, make_train

ATOL = 2e-3   # parameters are O(0.1)
RTOL = 1e-2   # eval returns are O(100)


def _setup(**overrides):
  cfg = make_config("smoke", env="point", **overrides)
  env = make_env("point", cfg.direction, cfg.episode_length)
  policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                             cfg.layer_norm)
  return cfg, env, policy


@pytest.fixture(scope="module")
def learned(long_run_jit):
  cfg, env, policy = _setup(steps=44_800)
  trainer = make_train(cfg, env, policy)
  state, metrics = long_run_jit(trainer.train)(jax.random.PRNGKey(0), cfg.hparams(), {})
  return cfg, metrics


def test_ddpg_learns_point_source_task(learned):
  cfg, metrics = learned
  returns = np.asarray(metrics["chunks"]["eval_return"])
  final = float(metrics["final"]["eval_return"])
  # Random policy scores ~0-150; full speed (5.66 m/s diagonal) for 100 steps is ~540.
  assert returns[0] < 200
  assert final > 300, (returns, final)
  assert bool(np.all(metrics["chunks"]["finite"]))


def test_distributional_critics_learn_point_source_task(long_run_jit):
  """critic_atoms=51 (C51 critics over the default support [-500, 500]): the same threshold."""
  cfg, env, policy = _setup(steps=44_800, critic_atoms=51)
  trainer = make_train(cfg, env, policy)
  state, metrics = long_run_jit(trainer.train)(jax.random.PRNGKey(0), cfg.hparams(), {})
  returns = np.asarray(metrics["chunks"]["eval_return"])
  final = float(metrics["final"]["eval_return"])
  assert jax.tree.leaves(state.learner.critic["out"])[0].shape[-1] == 51
  assert returns[0] < 200 and final > 300, (returns, final)


def test_eval_uses_full_episodes(learned):
  cfg, metrics = learned
  np.testing.assert_allclose(metrics["chunks"]["eval_length"], cfg.episode_length)


def _run_pair(cfg, env, policy, seeds):
  trainer = make_train(cfg, env, policy)
  keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
  hps = stack_hparams([cfg.hparams()] * len(seeds))
  return jax.jit(jax.vmap(trainer.train, in_axes=(0, 0, None)))(keys, hps, {})


def test_vmapped_seeds_match_single_runs_and_differ():
  cfg, env, policy = _setup(steps=9_600)
  state, metrics = _run_pair(cfg, env, policy, [0, 1])
  trainer = make_train(cfg, env, policy)
  single = jax.jit(trainer.train)
  for b, seed in enumerate([0, 1]):
    s_state, s_metrics = single(jax.random.PRNGKey(seed), cfg.hparams(), {})
    chex.assert_trees_all_close(jax.tree.map(lambda x: x[b], state.learner.policy),
                                s_state.learner.policy, atol=ATOL)
    np.testing.assert_allclose(metrics["final"]["eval_return"][b],
                               s_metrics["final"]["eval_return"], rtol=RTOL)
  a, b = [jax.tree.map(lambda x: x[i], state.learner.policy) for i in (0, 1)]
  assert any(not np.allclose(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def test_host_loop_matches_single_call():
  cfg, env, policy = _setup(steps=9_600)
  state, metrics = _run_pair(cfg, env, policy, [3])
  labels = [dict(method="pretrain", direction="any", seed=3)]
  res = run_training(cfg, env, policy, jnp.stack([jax.random.PRNGKey(3)]),
                     stack_hparams([cfg.hparams()]), {}, labels, quiet=True)
  chex.assert_trees_all_close(res.state.learner.policy, state.learner.policy, atol=ATOL)
  chex.assert_trees_all_close(res.state.learner.critic, state.learner.critic, atol=ATOL)
  assert int(res.state.iteration[0]) == int(state.iteration[0])
  np.testing.assert_allclose([r["eval_return"] for r in res.rows[:-1]],
                             metrics["chunks"]["eval_return"][0], rtol=RTOL)
  np.testing.assert_allclose(res.rows[-1]["eval_return"], metrics["final"]["eval_return"][0],
                             rtol=RTOL)


def test_staggered_eval_scores_the_snapshot_of_groups_minus_one_chunks_before():
  """Chunks of half an episode: two groups of eval envs, their episodes a chunk apart. Chunk k's
  eval is ``evaluate`` of the state at the start of chunk k - 1 (the same initial states, the
  same policy snapshot), chunk 0 gives none, and the runner's rows say so."""
  cfg, env, policy = _setup(steps=8_000, eval_every=1_600)   # 50 iterations, episodes of 100
  assert (cfg.iters_per_chunk, cfg.eval_groups, cfg.num_chunks) == (50, 2, 3)
  trainer = make_train(cfg, env, policy)
  hp = cfg.hparams()
  chunk, evaluate = jax.jit(trainer.chunk), jax.jit(trainer.evaluate)
  state = jax.jit(trainer.warmup)(jax.jit(trainer.init)(jax.random.PRNGKey(5), hp, {}), hp, {})
  assert state.env_state.obs.shape[0] == cfg.num_envs + 2 * cfg.num_eval_envs
  starts, chunks = [], []
  for _ in range(cfg.num_chunks):
    starts.append(state)
    state, metrics = chunk(state, hp, {})
    chunks.append(jax.device_get(metrics))
  assert [bool(m["eval_valid"]) for m in chunks] == [False, True, True]
  for k in (1, 2):
    expected = jax.device_get(evaluate(starts[k - 1], hp, {}))
    for name in ("eval_return", "eval_speed", "eval_length"):
      np.testing.assert_allclose(chunks[k][name], expected[name], rtol=1e-4, err_msg=name)
  assert float(chunks[1]["eval_return"]) != float(chunks[2]["eval_return"])
  np.testing.assert_allclose(chunks[1]["eval_length"], cfg.episode_length)

  labels = [dict(method="pretrain", direction="any", seed=5)]
  lines = []
  res = run_training(cfg, env, policy, jnp.stack([jax.random.PRNGKey(5)]),
                     stack_hparams([hp]), {}, labels, log=lines.append)
  first = cfg.warmup_iters * cfg.num_envs
  assert [r["env_steps"] for r in res.rows] == [first, first + 1_600, first + 4_800]
  assert [r["env_steps"] for r in res.rows] == eval_env_steps(cfg)
  np.testing.assert_allclose([r["eval_return"] for r in res.rows[:2]],
                             [float(chunks[1]["eval_return"]), float(chunks[2]["eval_return"])],
                             rtol=RTOL)
  assert "eval episodes staggered over 2 chunks" in lines[0], lines
  assert "first eval episode ends with chunk 2" in lines[1], lines
  # a target already reached at the jump-start stops only once an episode has ended: chunk 2
  early = run_training(cfg, env, policy, jnp.stack([jax.random.PRNGKey(5)]),
                       stack_hparams([hp]), {}, labels, quiet=True, target_return=-1e9)
  assert [r["env_steps"] for r in early.rows] == [first, first + 3_200]


@pytest.mark.fusion_emitters
def test_staggered_eval_leaves_training_bitwise_unchanged():
  """Four eval groups (chunks of a quarter episode) against one: the eval envs ride in the same
  batched env step but touch nothing the learner sees, and the PRNG keys follow iterations, not
  chunks, so the learned state and the final evaluation are bitwise those of one group."""
  runs = {}
  for every in (3_200, 800):
    cfg, env, policy = _setup(steps=9_600, eval_every=every)
    state, metrics = jax.jit(make_train(cfg, env, policy).train)(jax.random.PRNGKey(0),
                                                                 cfg.hparams(), {})
    runs[cfg.eval_groups] = (state, metrics)
  assert sorted(runs) == [1, 4]
  chex.assert_trees_all_equal(runs[4][0].learner, runs[1][0].learner)
  chex.assert_trees_all_equal(runs[4][1]["final"], runs[1][1]["final"])


@pytest.mark.fusion_emitters
def test_eval_apart_and_in_float32_leave_point_numbers_bitwise_unchanged_on_the_cpu():
  """``eval_step="apart"`` steps the eval envs in a step of their own; ``eval_precision=
  "highest"`` also traces the evaluation's policy and env step with float32 dots (HIGHEST),
  the training envs' step and the updates left at DEFAULT. The CPU has no TF32, and the point
  env's step (no dot) does not depend on the batch it is stepped in, so with highest (apart
  and float32) the whole state (learner, envs, eval accumulators), the rows and the final
  evaluation are bitwise the default's. (Ant's MJX step does: at a batch of N training envs
  against N plus the eval envs it parts in the last bits on the CPU too, and a smoke run's rows
  part from there.) An
  env that multiplies its action by the identity, a dot, shows where the step's precision goes
  (only lowered). Bitwise with XLA's default emitters (``fusion_emitters``): the older ones part
  programs of other structure by ~1e-8."""
  from hyperjax.train import at_precision

  class DotStep:   # the point env with a dot in its step (the point task's own has none)
    def __init__(self, env):
      self._env = env

    def __getattr__(self, name):
      return getattr(self._env, name)

    def step(self, state, action):
      return self._env.step(state, action @ jnp.eye(action.shape[-1]))

  def dots(text):
    precisions = re.findall(r"stablehlo\.dot_general\b[^\n]*precision = \[(\w+),", text)
    return {p: precisions.count(p) for p in set(precisions)}

  # Lowered: default with the point env, apart with the dot, highest with both; run: default
  # and highest (on the CPU, apart's arithmetic: the eval envs stepped apart).
  runs, counts = {}, {}
  for name, kw, envs in [("default", {}, ("plain",)), ("apart", dict(eval_step="apart"), ("dot",)),
                         ("highest", dict(eval_precision="highest"), ("dot", "plain"))]:
    cfg, env, policy = _setup(steps=6_400, eval_every=800, **kw)
    for which in envs:
      lowered = jax.jit(make_train(cfg, DotStep(env) if which == "dot" else env, policy).train
                        ).lower(jax.random.PRNGKey(0), cfg.hparams(), {})
      counts[name, which == "plain"] = dots(lowered.as_text())
    if "plain" in envs:   # the point env's own program runs
      runs[name] = lowered.compile()(jax.random.PRNGKey(0), cfg.hparams(), {})
  assert set(counts["default", True]) == set(counts["apart", False]) == {"DEFAULT"}
  plain, dotted = counts["highest", True], counts["highest", False]
  assert plain["HIGHEST"] > 0 and plain["DEFAULT"] > 0   # the evaluation's policy; the rest
  assert dotted["HIGHEST"] > plain["HIGHEST"]            # and the eval envs' step
  assert dotted["DEFAULT"] > plain["DEFAULT"]            # the training envs' step stays
  assert sum(dotted.values()) == sum(counts["apart", False].values())   # the same dots
  assert int(jnp.sum(runs["default"][1]["chunks"]["eval_valid"])) == 1
  chex.assert_trees_all_equal(runs["highest"], runs["default"])
  assert at_precision("default", _setup) is _setup   # default: the function itself, unwrapped
  for field, bad in (("eval_precision", "tf32"), ("eval_step", "split")):
    with pytest.raises(ValueError, match=f"unknown {field} '{bad}': expected one of"):
      make_config("smoke", env="point", **{field: bad})


def test_target_check_stops_once_the_params_at_a_chunks_end_reach_the_target(monkeypatch):
  """Stand-in programs with hand-set evaluations (nothing compiled): with 4 eval groups a chunk's
  row scores the params of 4 chunks before. After a row within ``target_check`` of the target
  the params at the chunk's end are evaluated at once; one short of the target is logged and
  changes nothing, the first that reaches it stops the run and is its final evaluation."""
  cfg = make_config("smoke", env="point", eval_every=800, steps=12_800)
  assert (cfg.eval_groups, cfg.num_chunks) == (4, 12)
  rows = {4: 100.0, 5: 210.0, 6: 220.0, 7: 250.0, 8: 300.0}   # chunk -> its row's mean
  params = {5: 280.0, 6: 320.0, 8: 330.0}   # chunks done -> the params' evaluation, mean
  evaluated = []   # the chunks done at each evaluate call
  chunks_run = []

  def metrics(mean):   # two runs, 10 either side of the mean
    return dict(finite=np.ones(2, bool), eval_return=np.array([mean - 10, mean + 10]),
                eval_length=np.full(2, 100.0))

  def chunk(done, hp, frozen):
    chunks_run.append(int(done) + 1)
    return done + 1, metrics(rows.get(int(done) + 1, 0.0))

  def evaluate(done, hp, frozen):
    evaluated.append(int(done))
    return metrics(params.get(int(done), 0.0))

  programs = Programs(keys=None, hparams=None, frozen=None, state_shape=None, compiled=dict(
      init=lambda *a: jnp.zeros((), jnp.int32), warmup=lambda s, *a: s, chunk=chunk,
      evaluate=evaluate))
  labels = [dict(method="pretrain", direction="any", seed=s) for s in (0, 1)]

  def run(config=cfg, **kw):
    evaluated.clear()
    chunks_run.clear()
    lines = []
    res = run_training(config, None, None, None, None, {}, labels, quiet=True, log=lines.append,
                       programs=programs, target_return=300.0, **kw)
    return res, lines, list(evaluated)

  res, lines, calls = run(target_check=100.0)   # rows of 200 and more are checked
  steps = [chunk_start_steps(cfg, k) for k in range(13)]
  assert calls == [5, 6]   # chunk 4's row (100) is not within 100 of 300; 6's check is final
  assert len(lines) == 1 and lines[0].startswith(
      f"[train] target return 300 reached: mean eval return 320.0 at {steps[6] / 1e3:.1f}k env "
      "steps (the params at the chunk's end, checked at once), known after "), lines
  assert [(r["env_steps"], r["eval_return"]) for r in res.rows] == [
      (steps[0], 90.0), (steps[0], 110.0), (steps[1], 200.0), (steps[1], 220.0),
      (steps[2], 210.0), (steps[2], 230.0), (steps[6], 310.0), (steps[6], 330.0)]
  assert int(res.state) == 6
  # Without checks the row of chunk 8 (the params of chunk 4's end) stops it, 2 chunks later.
  res, lines, calls = run()
  assert calls == [8] and int(res.state) == 8 and res.rows[-1]["eval_return"] == 340.0
  assert lines[0].startswith("[train] target return 300 reached: mean eval return 300.0 at "
                             f"{steps[4] / 1e3:.1f}k env steps, known after ")
  # A margin that no row comes within before the target (260: chunk 7's 250 is not): no check.
  assert run(target_check=40.0)[2] == [8]
  # With final_eval_envs a row never stops the run: one reaching the target is checked (a margin
  # of 0 without target_check), and a check short of it goes on (chunk 8's 290 here).
  wide = dataclasses.replace(cfg, final_eval_envs=64)
  params.update({8: 290.0, 9: 305.0})
  rows[9] = 310.0
  res, lines, calls = run(wide)
  assert calls == [8, 9] and int(res.state) == 9 and len(lines) == 1, (calls, lines)
  assert lines[0].startswith("[train] target return 300 reached: mean eval return 305.0 at "
                             f"{steps[9] / 1e3:.1f}k env steps (the params at the chunk's end")
  assert [r["eval_return"] for r in res.rows[-2:]] == [295.0, 315.0]
  assert run(wide, target_check=100.0)[2] == [5, 6]   # the margin given: as without N
  assert run(target_check=40.0)[2] == [8]   # without final_eval_envs chunk 8's row still stops it
  # A time limit right after a check that fell short (a clock of 10 s a chunk, a limit of 45 s:
  # after chunk 5): that check is the final evaluation, not run again.
  monkeypatch.setattr(runner, "time", types.SimpleNamespace(
      perf_counter=lambda: 10.0 * len(chunks_run)))
  res, lines, calls = run(target_check=100.0, time_limit_s=45.0)
  assert calls == [5] and int(res.state) == 5 and len(lines) == 1
  assert lines[0].startswith("[train] time limit of 45s reached after chunk 5")
  assert [(r["env_steps"], r["eval_return"], r["wall_s"]) for r in res.rows[-2:]] == [
      (steps[5], 270.0, 50.0), (steps[5], 290.0, 50.0)]


def test_eval_groups_are_bounded():
  assert make_config("smoke", eval_every=3_200).eval_groups == 1
  assert make_config("smoke", eval_every=416).eval_groups == 8   # 13 iterations, episodes of 100
  with pytest.raises(ValueError, match=r"eval_every=384 gives chunks of 12 iterations: an eval "
                     r"episode \(100 steps\) would span 9 chunks, more than 8; set "
                     r"eval_every >= 416"):
    make_config("smoke", eval_every=384)


def test_target_return_and_time_limit_stop_after_the_chunk_and_still_evaluate(long_run_options):
  """``target_return`` stops after the first chunk whose eval mean reaches it (>=), the time
  limit after the first chunk past it; either way the final evaluation runs at the env steps
  reached, and a target never reached changes nothing (bitwise on the CPU: all of it runs the
  same programs, compiled at the long runs' level). ``target_check`` evaluates the params at a
  chunk's end once its row is within the margin: short of the target it changes nothing, and
  reaching it stops the run there."""
  cfg, env, policy = _setup(steps=12_800)   # warm-up + 3 chunks of 3,200 env steps
  assert cfg.num_chunks == 3
  keys = jnp.stack([jax.random.PRNGKey(s) for s in (3, 4)])
  hps = stack_hparams([cfg.hparams()] * 2)
  labels = [dict(method="pretrain", direction="any", seed=s) for s in (3, 4)]
  compiler = Compiler(compiler_options=long_run_options)
  programs = compiler.add(cfg, env, policy, keys, hps, {})
  compiler.finish()

  def run(quiet=True, **kw):
    lines = []
    res = run_training(cfg, env, policy, keys, hps, {}, labels, quiet=quiet, programs=programs,
                       log=lines.append, **kw)
    return res, lines

  full, lines = run()
  assert lines == [] and [r["env_steps"] for r in full.rows[::2]] == [3200, 6400, 9600, 12800]
  means = [float(np.mean([r["eval_return"] for r in full.rows[2 * i: 2 * i + 2]]))
           for i in range(3)]   # the eval of each chunk (params at its start), mean of 2 seeds
  cases = [(dict(target_return=means[0]), 1), (dict(time_limit_s=1e-9), 1)]
  best = max(means)   # first reached at chunk means.index(best) + 1 (>=, not >)
  cases.append((dict(target_return=best), means.index(best) + 1))
  for kw, stop_after in cases:
    early, lines = run(**kw)
    assert len(lines) == (stop_after < 3), lines
    assert [r["env_steps"] for r in early.rows[::2]] == [3200 * (i + 1) for i in range(stop_after + 1)]
    # the chunks it ran are the full run's chunks, bitwise
    assert early.rows[: 2 * stop_after] == [dict(r, wall_s=e["wall_s"]) for r, e in
                                           zip(full.rows[: 2 * stop_after], early.rows)]
    assert int(early.state.iteration[0]) == cfg.warmup_iters + stop_after * cfg.iters_per_chunk
  assert run(target_return=means[0])[1][0].startswith("[train] target return ")
  assert run(time_limit_s=1e-9)[1][0].startswith("[train] time limit of 0s reached after chunk 1")

  # A target check evaluates the params at a chunk's end (groups = 1 here: a chunk's row scores
  # the params at its start) with the final evaluation's program, after a chunk whose row is
  # within the margin of the target: here only the better of chunks 1 and 2 (none after the
  # last chunk). One that falls short changes nothing: the rows and the final state are bitwise
  # the full run's.
  evaluate = programs.compiled["evaluate"]
  checks = {}   # chunk (1-based) -> mean eval return of the params at its end, as a check sees it

  def record(k, state):
    checks[k + 1] = float(np.mean(np.asarray(evaluate(state, hps, {})["eval_return"], np.float64)))

  within = 1 + int(means[1] > means[0])   # the chunk (1 or 2) whose row is within the margin
  unreached, lines = run(quiet=False, target_return=1e9, target_check=1e9 - means[within - 1],
                         on_chunk=record)
  assert [dict(r, wall_s=0) for r in unreached.rows] == [dict(r, wall_s=0) for r in full.rows]
  chex.assert_trees_all_equal(unreached.state, full.state)
  assert [line for line in lines if "target check" in line] == [
      f"[train] target check after chunk {within}: mean eval return {checks[within]:.1f} at "
      f"{3.2 * (within + 1):.1f}k env steps, below 1e+09"]
  # With one eval group a chunk's row scores the params at its start, so the check after chunk c
  # scores what chunk c + 1's row does (the same reset states, another program).
  assert [checks[c] for c in (1, 2)] == pytest.approx(means[1:3], rel=1e-5)


def test_programs_compiled_together_give_the_same_runs():
  """Transfer compiles several batches' programs concurrently before running them: each run must
  be bitwise what compiling it alone gives (same programs, same inputs, same device)."""
  cfg, env, policy = _setup(steps=6_400)
  batches = []
  for seeds in ([3], [4, 5]):
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    batches.append((keys, stack_hparams([cfg.hparams()] * len(seeds)),
                    [dict(method="pretrain", direction="any", seed=s) for s in seeds]))
  compiler = Compiler()
  together = [compiler.add(cfg, env, policy, k, h, {}) for k, h, _ in batches]
  assert compiler.finish() == together
  assert set(together[0].compiled) == {"init", "warmup", "chunk", "evaluate"}
  assert together[0].compile_s == together[1].compile_s > 0
  for (keys, hps, labels), programs in zip(batches, together):
    ahead = run_training(cfg, env, policy, keys, hps, {}, labels, quiet=True, programs=programs)
    alone = run_training(cfg, env, policy, keys, hps, {}, labels, quiet=True)
    chex.assert_trees_all_equal(ahead.state.learner.policy, alone.state.learner.policy)
    assert [r["eval_return"] for r in ahead.rows] == [r["eval_return"] for r in alone.rows]


def test_trace_cache_skips_tracing_and_gives_the_same_runs(tmp_path, monkeypatch):
  """With a trace cache, the first run exports its four programs into it and a later one (a
  new ``Cache``, as a new process has) loads all four without tracing any trainer function;
  both runs are bitwise the run without a cache, with the same donated bytes. Another static
  config field or another input shape is another key: traced again, into new files."""
  from hyperjax import runner, tracecache
  cfg, env, policy = _setup(steps=6_400)
  keys = jnp.stack([jax.random.PRNGKey(3)])
  hps = stack_hparams([cfg.hparams()])
  labels = [dict(method="pretrain", direction="any", seed=3)]
  plain = run_training(cfg, env, policy, keys, hps, {}, labels, quiet=True)
  folder = tmp_path / "traces"
  keyed, real_key = [], tracecache.key
  monkeypatch.setattr(tracecache, "key", lambda cfg, name, args: (
      keyed.append((name, args)), real_key(cfg, name, args))[1])
  first = prepare(cfg, env, policy, keys, hps, {}, trace_cache=tracecache.Cache(str(folder)))
  assert first.from_trace_cache == () and len(os.listdir(folder)) == 4
  # Every program is keyed by the init's inputs, never by a TrainState: MJX's state prints its
  # static fields with objects' addresses, which another process would print otherwise.
  assert [name for name, _ in keyed] == ["init", "chunk", "warmup", "evaluate"]
  assert all(args[0] is keys and args[1] is hps for _, args in keyed)

  traced = []
  make_train = runner.make_train

  def counting(*args, **kwargs):   # every trainer function records each time it is traced
    trainer = make_train(*args, **kwargs)
    return type(trainer)(*[lambda *a, f=f, n=n: (traced.append(n), f(*a))[1]
                           for n, f in zip(trainer._fields, trainer)])

  monkeypatch.setattr(runner, "make_train", counting)
  lines = []
  second = run_training(cfg, env, policy, keys, hps, {}, labels, log=lines.append,
                        trace_cache=tracecache.Cache(str(folder)))
  assert traced == [] and "(init, warmup, chunk, evaluate loaded from the trace cache" in lines[0]
  for result in (second, run_training(cfg, env, policy, keys, hps, {}, labels, quiet=True,
                                      programs=first)):
    chex.assert_trees_all_equal(result.state, plain.state)
    assert [r["eval_return"] for r in result.rows] == [r["eval_return"] for r in plain.rows]
    # the chunk still donates its state: XLA aliases the same bytes (the replay buffer's)
    assert result.memory["alias_bytes"] == plain.memory["alias_bytes"] > 0
  seeds_2 = prepare(cfg, env, policy, jnp.stack([keys[0]] * 2),
                    stack_hparams([cfg.hparams()] * 2), {}, names=("init",),
                    trace_cache=tracecache.Cache(str(folder)))
  wider = dataclasses.replace(cfg, critic_hidden=(32, 32))
  other = prepare(wider, env, policy, keys, hps, {}, names=("init",),
                  trace_cache=tracecache.Cache(str(folder)))
  assert seeds_2.from_trace_cache == other.from_trace_cache == () and len(os.listdir(folder)) == 6
  assert "init" in traced


def test_trace_cache_traces_again_past_a_broken_file_or_without_flatbuffers(tmp_path,
                                                                             monkeypatch):
  """A cache file that does not load is traced again and replaced, with one line saying so; a
  file that cannot be stored (a full disk) leaves the run as it was, with one line; where a
  program cannot be exported (here: no flatbuffers), the run traces as without a cache and says
  that once."""
  from hyperjax import tracecache
  cfg, env, policy = _setup(steps=6_400)
  keys = jnp.stack([jax.random.PRNGKey(3)])
  hps = stack_hparams([cfg.hparams()])
  folder = tmp_path / "traces"
  state = prepare(cfg, env, policy, keys, hps, {}, names=("init",),
                  trace_cache=tracecache.Cache(str(folder))).compiled["init"](keys, hps, {})
  (path,) = folder.iterdir()
  path.write_bytes(b"not a pickle")
  lines = []
  again = prepare(cfg, env, policy, keys, hps, {}, names=("init",),
                  trace_cache=tracecache.Cache(str(folder), log=lines.append))
  assert again.from_trace_cache == () and len(lines) == 1 and "unreadable" in lines[0]
  chex.assert_trees_all_equal(again.compiled["init"](keys, hps, {}), state)
  assert tracecache.Cache(str(folder)).lower(cfg, "init", lambda *a: None, (keys, hps, {}),
                                              key_args=(keys, hps, {}))[1]

  def disk_full(*args, **kwargs):
    raise OSError(28, "No space left on device")

  with monkeypatch.context() as m:
    m.setattr(tracecache.tempfile, "mkstemp", disk_full)
    lines = []
    full = prepare(cfg, env, policy, keys, hps, {}, names=("init",),
                   trace_cache=tracecache.Cache(str(tmp_path / "full"), log=lines.append))
  assert len(lines) == 1 and lines[0].startswith("[trace-cache] could not store init-")
  assert lines[0].endswith(" (No space left on device)") and full.from_trace_cache == ()
  assert list((tmp_path / "full").iterdir()) == []
  chex.assert_trees_all_equal(full.compiled["init"](keys, hps, {}), state)

  def no_flatbuffers(self):   # what jax.export raises without the package
    raise ImportError("Please install 'flatbuffers' in order to use Exported serialization")

  monkeypatch.setattr(jax.export.Exported, "serialize", no_flatbuffers)
  lines = []
  plain = prepare(cfg, env, policy, keys, hps, {}, names=("init", "evaluate"),
                  trace_cache=tracecache.Cache(str(tmp_path / "none"), log=lines.append))
  assert plain.from_trace_cache == () and not (tmp_path / "none").exists()
  assert len(lines) == 1 and "tracing as without --trace-cache" in lines[0], lines
  chex.assert_trees_all_equal(plain.compiled["init"](keys, hps, {}), state)


def test_compiler_options_reach_xla(long_run_options):
  """``prepare``/``Compiler`` hand ``compiler_options`` to XLA's compile: XLA names an unknown
  option, and a known one builds the same init (it draws the same params)."""
  cfg, env, policy = _setup(steps=6_400)
  keys = jnp.stack([jax.random.PRNGKey(3)])
  hps = stack_hparams([cfg.hparams()])
  with pytest.raises(jax.errors.JaxRuntimeError, match="xla_no_such_option"):
    prepare(cfg, env, policy, keys, hps, {}, names=("init",),
            compiler_options={"xla_no_such_option": 1})
  states = [prepare(cfg, env, policy, keys, hps, {}, names=("init",), compiler_options=options)
            .compiled["init"](keys, hps, {}) for options in (None, long_run_options)]
  chex.assert_trees_all_close(states[0].learner.policy, states[1].learner.policy)


def test_program_memory_counts_the_replay_buffers_of_every_seed():
  cfg, env, policy = _setup(steps=6_400)
  peaks = []
  for n in (1, 2):
    keys = jnp.stack([jax.random.PRNGKey(s) for s in range(n)])
    programs, lowered = lower_programs(cfg, env, policy, keys, stack_hparams([cfg.hparams()] * n),
                                       {}, names=("chunk",))
    memory = program_memory(lowered["chunk"].compile())
    # The chunk's inputs hold each seed's buffer: obs, next_obs (2 x 4 floats), action (2),
    # reward, terminated, done: 13 x 4 bytes per transition, at least.
    assert memory["argument_bytes"] >= n * cfg.buffer_size * 13 * 4, memory
    assert memory["peak_bytes"] >= memory["argument_bytes"]
    peaks.append(memory["peak_bytes"])
  assert 1.8 < peaks[1] / peaks[0] < 2.2, peaks


def test_unalias_copies_shared_buffers_only():
  """Before the state is donated: leaves sharing a buffer (with each other or with an input) get
  their own; the others, the replay buffers among them, are not copied (no doubled memory)."""
  ptr = lambda x: x.unsafe_buffer_pointer()
  shared, big, hp = jnp.zeros(3), jnp.ones((1000, 8)), jnp.full((2,), 0.5)
  state = {"a": shared, "b": shared, "buffer": big, "task": hp, "empty": jnp.zeros((0,))}
  out = unalias(state, inputs={"task": hp})
  assert ptr(out["a"]) == ptr(shared) and ptr(out["b"]) != ptr(shared)
  assert ptr(out["buffer"]) == ptr(big)
  assert ptr(out["task"]) != ptr(hp)
  chex.assert_trees_all_equal(out, state)


def test_chunk_is_traced_once():
  cfg, env, policy = _setup(steps=9_600)
  trainer = make_train(cfg, env, policy)
  chunk = jax.jit(chex.assert_max_traces(trainer.chunk, n=1))
  hp = cfg.hparams()
  state = jax.jit(trainer.warmup)(jax.jit(trainer.init)(jax.random.PRNGKey(0), hp, {}), hp, {})
  for _ in range(3):
    state, _ = chunk(state, hp, {})
  # Another value of a traced hyperparameter must not retrace either.
  state, _ = chunk(state, hp.replace(actor_lr=jnp.float32(1e-2)), {})
  chex.clear_trace_counter()


def test_vmap_over_traced_hyperparameters_is_one_program():
  # The program of test_vmapped_seeds_match_single_runs_and_differ's pair (the rates are traced),
  # which the compilation cache then holds: this test took 11.3 s of CPU so, against 18.5 s
  # compiling it at level 1 (long_run_jit) to run faster (this project's 2-core CPU, 2026-12-24).
  cfg, env, policy = _setup(steps=9_600)
  trainer = make_train(cfg, env, policy)
  lrs = [1e-4, 3e-3]
  hps = stack_hparams([cfg.hparams().replace(actor_lr=jnp.float32(lr), critic_lr=jnp.float32(lr))
                       for lr in lrs])
  keys = jnp.stack([jax.random.PRNGKey(0)] * 2)
  train = jax.jit(jax.vmap(trainer.train, in_axes=(0, 0, None)))
  state, metrics = train(keys, hps, {})
  assert train._cache_size() == 1
  # Same seed, different learning rates: different critics.
  c0, c1 = [jax.tree.map(lambda x: x[i], state.learner.critic) for i in (0, 1)]
  assert any(not np.allclose(x, y) for x, y in zip(jax.tree.leaves(c0), jax.tree.leaves(c1)))


def test_same_seed_and_config_are_bitwise_identical():
  cfg, env, policy = _setup(steps=6_400)
  trainer = make_train(cfg, env, policy)
  a = jax.jit(trainer.train)(jax.random.PRNGKey(11), cfg.hparams(), {})
  b = jax.jit(trainer.train)(jax.random.PRNGKey(11), cfg.hparams(), {})
  for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
    np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("unroll", [1, 2])
def test_static_actor_schedule_matches_the_cond_schedule(unroll):
  # 4 updates per step, actor every 2nd: the static schedule (no lax.cond) must run the same
  # sequence of updates as the counter-driven cond, unrolled or not.
  cfg, env, policy = _setup(steps=6_400, updates_per_step=4, policy_delay=2,
                            update_unroll=unroll)
  hp, key = cfg.hparams(), jax.random.PRNGKey(5)
  static = jax.jit(make_train(cfg, env, policy, static_delay=True).train)(key, hp, {})
  cond = jax.jit(make_train(cfg, env, policy, static_delay=False).train)(key, hp, {})
  chex.assert_trees_all_close(static[0].learner.policy, cond[0].learner.policy, atol=ATOL)
  chex.assert_trees_all_close(static[0].learner.critic, cond[0].learner.critic, atol=ATOL)
  assert int(static[0].learner.updates) == int(cond[0].learner.updates)
  np.testing.assert_allclose(static[1]["final"]["eval_return"], cond[1]["final"]["eval_return"],
                             rtol=RTOL)
  # Half of the updates step the actor, in both.
  for _, metrics in (static, cond):
    assert float(metrics["chunks"]["actor_loss"][0]) != 0.0


@pytest.mark.parametrize("static", [True, False])
def test_critic_warmup_holds_the_actor_bitwise_then_releases_it(static):
  # critic_warmup_steps=3,200 of the smoke preset's 32 envs: 100 iterations x 2 updates, the
  # whole first chunk. The critics learn in it; the actor's params, Adam state and target stay
  # bitwise as they started (both actor schedules), and the second chunk moves them.
  cfg, env, policy = _setup(critic_warmup_steps=3_200)
  assert cfg.critic_warmup_updates == 200 == cfg.iters_per_chunk * cfg.updates_per_step
  trainer = make_train(cfg, env, policy, static_delay=static)
  hp, chunk = cfg.hparams(), jax.jit(trainer.chunk)
  start = jax.jit(trainer.warmup)(trainer.init(jax.random.PRNGKey(2), hp, {}), hp, {})
  first, m1 = chunk(start, hp, {})
  second, m2 = chunk(first, hp, {})
  held = lambda s: (s.learner.policy, s.learner.policy_opt, s.learner.policy_target)
  for x, y in zip(jax.tree.leaves(held(first)), jax.tree.leaves(held(start))):
    np.testing.assert_array_equal(x, y)
  assert float(m1["actor_loss"]) == 0.0 and float(m2["actor_loss"]) != 0.0
  moved = lambda a, b: any(not np.array_equal(x, y)
                           for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))
  assert moved(first.learner.critic, start.learner.critic)
  assert moved(first.learner.critic_target, start.learner.critic_target)
  assert moved(second.learner.policy, first.learner.policy)
  assert int(second.learner.updates) == 400


def test_policy_warmup_writes_the_initial_policys_actions_with_its_noise():
  # warmup_actions=policy: the buffer's warm-up actions are the initial actor's on the written
  # observations (obs_norm off, so no running statistics in between), plus the exploration noise
  # (std 0.3 for every env here), clipped to [-1, 1]; uniform: random actions, not the actor's.
  def warm(**overrides):
    cfg, env, policy = _setup(obs_norm=False, expl_noise_min=-1.0, **overrides)
    trainer = make_train(cfg, env, policy)
    hp = cfg.hparams()
    state = jax.jit(trainer.warmup)(trainer.init(jax.random.PRNGKey(4), hp, {}), hp, {})
    rows = int(state.buffer.count)
    assert rows == cfg.warmup_iters == 100
    data = jax.tree.map(lambda x: np.asarray(x[:rows]), state.buffer.data)
    own = np.asarray(policy.apply(state.learner.policy, {}, data["obs"], None))
    return data["action"], own

  action, own = warm(warmup_actions="policy", expl_noise=0.0)
  np.testing.assert_allclose(action, np.clip(own, -1.0, 1.0), atol=1e-6)
  action, own = warm(warmup_actions="policy", expl_noise=0.3)
  inside = np.abs(action) < 0.999   # not clipped
  assert 0.27 < np.std((action - own)[inside]) < 0.33
  action, own = warm(warmup_actions="uniform")
  assert np.abs(action - own).mean() > 0.3 and 0.45 < np.abs(action).mean() < 0.55


@pytest.mark.parametrize("static", [True, False])
def test_presampled_batches_are_the_per_update_batches(static):
  # All of an iteration's batches drawn before its updates (one vmapped sample) must give the
  # updates exactly the batches they drew one at a time: same learner after the iteration.
  from hyperjax.buffer import make_buffer
  from hyperjax.ddpg import make_update
  from hyperjax.train import make_learn
  cfg, env, policy = _setup(steps=6_400, updates_per_step=4, policy_delay=2, n_step=3)
  hp, key = cfg.hparams(), jax.random.PRNGKey(3)
  trainer = make_train(cfg, env, policy)
  state = jax.jit(trainer.warmup)(jax.jit(trainer.init)(key, hp, {}), hp, {})
  buffer = make_buffer(cfg.buffer_size, cfg.num_envs, env.observation_size, env.action_size,
                       cfg.batch_size, cfg.n_step)
  _, update = make_update(cfg, policy)
  out = {}
  for presample in (True, False):
    learn = make_learn(cfg, policy, buffer, update, static, presample)
    out[presample] = jax.jit(learn)(state.learner, state.buffer, {}, hp, jax.random.PRNGKey(9))
  chex.assert_trees_all_close(out[True], out[False], atol=1e-6, rtol=1e-6)
  # presample=None takes the config's field (the `cpu` preset sets it false): the same program.
  per_update_cfg = make_config("smoke", env="point", steps=6_400, updates_per_step=4,
                               policy_delay=2, n_step=3, presample=False)
  learn = make_learn(per_update_cfg, policy, buffer, update, static)
  chex.assert_trees_all_equal(
      jax.jit(learn)(state.learner, state.buffer, {}, hp, jax.random.PRNGKey(9)), out[False])
  # The updates did move the learner (the comparison above is not between two no-ops).
  moved = [not np.allclose(a, b) for a, b in zip(jax.tree.leaves(out[True][0].critic),
                                                jax.tree.leaves(state.learner.critic))]
  assert any(moved)


def test_flat_optimizer_is_the_per_array_optimizer():
  # Adam and Polyak averaging on each network's raveled parameters: elementwise, so the same
  # run as per parameter array, up to float rounding; its optimizer state is one vector.
  cfg, env, policy = _setup(steps=6_400, max_grad_norm=1.0)
  flat_cfg = make_config("smoke", env="point", steps=6_400, max_grad_norm=1.0,
                         flat_optimizer=True)
  hp, key = cfg.hparams(), jax.random.PRNGKey(4)
  tree = jax.jit(make_train(cfg, env, policy).train)(key, hp, {})
  flat = jax.jit(make_train(flat_cfg, env, policy).train)(key, hp, {})
  for part in ("policy", "critic", "policy_target", "critic_target"):
    chex.assert_trees_all_close(getattr(flat[0].learner, part), getattr(tree[0].learner, part),
                                atol=ATOL)
  mu = flat[0].learner.critic_opt[1].mu   # (clip state, Adam state): one raveled vector
  assert mu.ndim == 1 and mu.size == sum(x.size for x in jax.tree.leaves(tree[0].learner.critic))
  np.testing.assert_allclose(flat[1]["final"]["eval_return"], tree[1]["final"]["eval_return"],
                             rtol=RTOL)


def test_bf16_critics_are_close_to_float32_but_not_equal():
  from hyperjax import networks
  key = jax.random.PRNGKey(0)
  params = networks.critic_init(key, 6, 2, (64, 64), True)
  obs, act = jax.random.normal(key, (32, 6)), jnp.tanh(jax.random.normal(key, (32, 2)))
  q32 = networks.critic_apply(params, obs, act)
  q16 = networks.critic_apply(params, obs, act, jnp.bfloat16)
  assert q16.dtype == jnp.float32 and q16.shape == (2, 32)
  np.testing.assert_allclose(q16, q32, atol=0.05 * float(jnp.abs(q32).max()))
  assert not np.array_equal(q16, q32)


def test_sweep_script_ranks_grid_points(tmp_path):
  import importlib.util, os
  path = os.path.join(os.path.dirname(__file__), "..", "experiments", "sweep.py")
  spec = importlib.util.spec_from_file_location("sweep", path)
  sweep = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(sweep)
  out = tmp_path / "sw"
  assert sweep.main(["--preset", "smoke", "--env", "point", "--steps", "6400", "--seeds", "2",
                     "--grid", "actor_lr=1e-4,1e-3", "--out", str(out), "--quiet"]) == 0
  table = (out / "sweep.md").read_text().splitlines()
  assert len(table) == 2 + 2 and "actor_lr" in table[2]
  rows = (out / "sweep.csv").read_text().splitlines()
  assert len(rows) == 1 + 2 * 2   # header + grid points x seeds
  finals = [float(line.split("|")[4].split("±")[0]) for line in table[2:]]
  assert finals == sorted(finals, reverse=True)
  assert sweep.main(["--grid", "nope=1"]) == 2
  assert sweep.main(["--grid", "actor_anchor=0,1"]) == 2   # transfer's: pretraining has no LLP
  assert table[2].endswith("| - | - |")   # rank 1 is not compared with itself
  # By hand: finals 10, 12 (seeds 0, 1) against 0, 1 and 11, 11. Paired by seed, point 3's
  # differences from point 2 are +1, -1 (0 +- 12.71 on 1 dof), point 1's -10, -11.
  lines = sweep.ranking_table([dict(point=dict(a=p), seed=s, final=f)
                               for p, fs in ((1, (0.0, 1.0)), (2, (10.0, 12.0)), (3, (11.0, 11.0)))
                               for s, f in reversed(list(enumerate(fs)))])
  assert [line.split(" | ")[1] for line in lines[2:]] == ['{"a": 2}', '{"a": 3}', '{"a": 1}']
  assert lines[3] == '| 2 | {"a": 3} | 2 | 11.0 ± 0.0 | +0.0 [-12.7, +12.7] | 0.50 |'
  assert lines[4] == '| 3 | {"a": 1} | 2 | 0.5 ± 0.5 | -10.5 [-16.9, -4.1] | 0.00 |'


SWEEP_BAD_INPUT = [
    (["--grid", "layer_norm=ture"],
     "grid item 'layer_norm=ture': expected true or false, got 'ture'"),
    (["--grid", "batch_size=1.5"], "grid item 'batch_size=1.5': expected an integer, got '1.5'"),
    (["--grid", "actor_lr=abc"], "grid item 'actor_lr=abc': expected a number, got 'abc'"),
    (["--grid", "actor_lr="], "grid item 'actor_lr=': expected a number, got ''"),
    (["--grid", "actor_lr=1e-4,1e-4"], "grid item 'actor_lr=1e-4,1e-4' lists '1e-4' twice"),
    (["--grid", "tau=0.005", "tau=0.05"], "tau is in the grid twice"),
    (["--grid", "actor_hidden=64x64,6x"], None),   # "6x" is (6,): a valid one-layer width
    (["--grid", "actor_hidden=64x64,ax4"], "grid item 'actor_hidden=64x64,ax4': expected "
                                            "comma-separated integers"),
    (["--seeds", "0"], "--seeds must be positive, got 0"),
    (["--seeds", "-2"], "--seeds must be positive, got -2"),
    (["--seeds", "two"], "argument --seeds: expected an integer, got 'two'"),
    (["--seeds", "1e20"], "--seeds 100000000000000000000 is more than one program can hold"),
    (["--out", "{existing}"], "already exists: pass --force"),
    (["--set", "gamma=1.0"], "gamma must be in (0, 1), got 1.0"),
    (["--no-such-option"], "unrecognized arguments: --no-such-option"),
]


@pytest.mark.parametrize("argv, message", SWEEP_BAD_INPUT, ids=lambda v: " ".join(v)
                         if isinstance(v, list) else None)
def test_sweep_bad_input_is_one_line_exit_2_and_writes_nothing(argv, message, tmp_path,
                                                               monkeypatch, capsys):
  """The sweep's own checks, before anything compiles: a bool, int or tuple value the CLI would
  refuse, a value or a field listed twice (their seeds would pool into one row), no seeds, an
  --out that exists; each one line on stderr, exit 2, no run directory."""
  import importlib.util
  spec = importlib.util.spec_from_file_location("sweep", os.path.join(
      os.path.dirname(__file__), "..", "experiments", "sweep.py"))
  sweep = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(sweep)
  (tmp_path / "existing").mkdir()
  monkeypatch.chdir(tmp_path)
  argv = [a.replace("{existing}", str(tmp_path / "existing")) for a in argv]
  if message is None:   # valid: parsed as the CLI parses --actor-hidden
    assert sweep.parse_grid(argv[1:]) == {"actor_hidden": [(64, 64), (6,)]}
    return
  assert sweep.main(["--preset", "smoke", "--env", "point", *argv]) == 2
  err = capsys.readouterr().err
  assert err.count("\n") == 1 and err.startswith("sweep: error: ") and message in err, err
  assert sorted(os.listdir(tmp_path)) == ["existing"] and not os.listdir(tmp_path / "existing")


def _first_iteration_reference(cfg, env, policy, state, hp):
  """What one iteration's updates give when they sample ``state.buffer`` as it was before the
  iteration's env step (env_overlap delay/stream): ``make_learn`` on the old buffer, with the
  observation statistics updated from the step's observations first."""
  from hyperjax.buffer import make_buffer
  from hyperjax.ddpg import make_update
  from hyperjax.normalize import update_stats
  from hyperjax.train import make_learn
  buffer = make_buffer(cfg.buffer_size, cfg.num_envs, env.observation_size, env.action_size,
                       cfg.batch_size, cfg.n_step)
  _, update = make_update(cfg, policy)
  learn = make_learn(cfg, policy, buffer, update)
  learner = state.learner.replace(obs_stats=update_stats(
      state.learner.obs_stats, state.env_state.obs[:cfg.num_envs]))
  key_updates = jax.random.split(state.key, 3)[2]   # the chunk's first iteration's split
  return jax.jit(learn)(learner, state.buffer, {}, hp, key_updates)[0]


@pytest.mark.fusion_emitters
def test_env_overlap_updates_sample_the_buffer_from_before_the_step():
  """env_overlap delay: an iteration's updates do not see that iteration's transitions (so they
  need not wait for its env step); off: they do. One-iteration chunks (1-step episodes) make
  the first iteration's learner observable."""
  n = make_config("smoke", env="point").num_envs
  small = dict(steps=80 * n, episode_length=1, eval_every=n, warmup_steps=20 * n)
  learners = {}
  for mode in ("off", "delay"):
    cfg, env, policy = _setup(env_overlap=mode, **small)
    assert cfg.iters_per_chunk == 1
    trainer, hp = make_train(cfg, env, policy), cfg.hparams()
    state = jax.jit(trainer.warmup)(jax.jit(trainer.init)(jax.random.PRNGKey(3), hp, {}), hp, {})
    after, _ = jax.jit(trainer.chunk)(state, hp, {})
    reference = _first_iteration_reference(cfg, env, policy, state, hp)
    learners[mode] = (after.learner, reference)
    # Either way the step's transitions are in the buffer afterwards (one row of all envs).
    assert int(after.buffer.count) == int(state.buffer.count) + 1
  after, reference = learners["delay"]
  chex.assert_trees_all_equal(after.critic, reference.critic)
  chex.assert_trees_all_equal(after.policy, reference.policy)
  after, reference = learners["off"]
  assert not all(np.array_equal(a, b) for a, b in
                 zip(jax.tree.leaves(after.critic), jax.tree.leaves(reference.critic)))


@pytest.mark.fusion_emitters
def test_env_overlap_stream_is_delay_with_the_env_step_on_a_second_stream():
  """stream: the same numbers as delay (the annotation only says where the step runs; off a GPU
  XLA ignores it), and its program carries the stream annotation where delay's does not."""
  outs, texts = {}, {}
  for mode in ("delay", "stream"):
    cfg, env, policy = _setup(steps=6_400, env_overlap=mode)
    trainer, hp, key = make_train(cfg, env, policy), cfg.hparams(), jax.random.PRNGKey(5)
    lowered = jax.jit(trainer.train).lower(key, hp, {})   # traced once: its text, then its run
    texts[mode] = lowered.as_text()
    outs[mode] = lowered.compile()(key, hp, {})
  chex.assert_trees_all_equal(outs["stream"][0].learner, outs["delay"][0].learner)
  np.testing.assert_array_equal(outs["stream"][1]["chunks"]["eval_return"],
                                outs["delay"][1]["chunks"]["eval_return"])
  assert '_xla_stream_annotation = "1"' in texts["stream"]
  assert "_xla_stream_annotation" not in texts["delay"]


def test_the_env_step_is_traced_once_for_all_four_programs(monkeypatch):
  """init, warm-up, chunk and evaluation all step the env; its step runs under one jit, so JAX
  traces it once (on Ant, tracing MJX's step was half of lowering the four programs)."""
  cfg, env, policy = _setup()
  calls = []
  step = env.step
  monkeypatch.setattr(env, "step", lambda state, action: calls.append(1) or step(state, action))
  keys = jnp.stack([jax.random.PRNGKey(0)])
  lower_programs(cfg, env, policy, keys, stack_hparams([cfg.hparams()]), {})
  assert len(calls) == 1


def test_on_gpu_stream_uses_jax_0_11s_function_transform(monkeypatch):
  """jax 0.11 made ``compute_on`` a function transform with keyword-only ``compute_type`` and
  ``out_memory_spaces`` (the eleventh GPU session's stream run failed on the 0.10 spelling):
  on_gpu_stream passes both, device memory for every output, and calls the transformed step."""
  import jax.experimental.compute_on as compute_on_module
  from hyperjax.train import on_gpu_stream
  seen = {}

  def compute_on(f=None, *, compute_type, out_memory_spaces, compiler_options=None):
    seen.update(compute_type=compute_type, out_memory_spaces=out_memory_spaces)
    return lambda *args: ("transformed", f(*args))

  monkeypatch.setattr(compute_on_module, "compute_on", compute_on)
  step = on_gpu_stream(lambda state, action: state + action, 2)
  assert step(1, 2) == ("transformed", 3)
  assert seen == dict(compute_type="gpu_stream:2", out_memory_spaces=jax.memory.Space.Device)


def test_env_overlap_learns_point_source_task(long_run_jit):
  cfg, env, policy = _setup(steps=44_800, env_overlap="delay")
  state, metrics = long_run_jit(make_train(cfg, env, policy).train)(jax.random.PRNGKey(0),
                                                                   cfg.hparams(), {})
  returns = np.asarray(metrics["chunks"]["eval_return"])
  final = float(metrics["final"]["eval_return"])
  assert returns[0] < 200 and final > 300, (returns, final)
