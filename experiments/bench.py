"""`make bench`: side-by-side measurements on the present accelerator, one command, one run.

1. Bare env throughput (random actions, auto-reset, one jitted lax.scan of steps) of our Ant
   source task and of Brax's own ``ant`` (MJX backend) at several batch sizes.
2. Our trainer's time-to-threshold on the source task (PRESET=fast), compile included.
3. Brax's own PPO and SAC on the same env and threshold, with their published Ant settings.
4. Seed scaling under vmap (1, 4, 16 seeds): wall-clock and ratio to one seed.
5. Compile time and peak GPU memory.
Writes ``bench.json``, a Markdown table (``bench.md``: time to threshold, and each trainer's eval
return at equal wall-clock) and, when trainers ran, ``bench.png`` (eval return against wall-clock)
to --out; ``--tiny`` is the CPU version the tests run (no timing is asserted there).
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import jax.numpy as jnp
import numpy as np


def _time_rollout(reset_fn, step_fn, action_size, num_envs: int, steps: int) -> dict:
  """Env steps/s of ``steps`` sequential batched steps with uniform random actions."""
  key = jax.random.PRNGKey(0)
  state = jax.jit(reset_fn)(jax.random.split(key, num_envs))

  @jax.jit
  def rollout(state, key):
    def body(carry, k):
      action = jax.random.uniform(k, (num_envs, action_size), minval=-1, maxval=1)
      return step_fn(carry, action), None
    state, _ = jax.lax.scan(body, state, jax.random.split(key, steps))
    return state

  t = time.perf_counter()
  compiled = rollout.lower(state, key).compile()
  compile_s = time.perf_counter() - t
  state = jax.block_until_ready(compiled(state, key))   # warm-up
  times = []
  for i in range(3):
    t = time.perf_counter()
    state = jax.block_until_ready(compiled(state, jax.random.fold_in(key, i)))
    times.append(time.perf_counter() - t)
  best = float(np.median(times))
  return dict(num_envs=num_envs, steps=steps, seconds=best, env_steps_per_s=num_envs * steps / best,
              ms_per_step=1e3 * best / steps, compile_s=compile_s)


def env_throughput(env, num_envs: int, steps: int) -> dict:
  """Our (unbatched) env, vmapped."""
  return _time_rollout(jax.vmap(env.reset), jax.vmap(env.step), env.action_size, num_envs, steps)


def peak_memory_gb() -> float | None:
  try:
    stats = jax.devices()[0].memory_stats()
    return stats.get("peak_bytes_in_use", 0) / 2**30 if stats else None
  except Exception:  # CPU has no memory stats
    return None


def bench_envs(sizes, steps, log):
  from brax import envs as brax_envs
  from hyperjax.envs import make_env
  ours = make_env("ant")
  theirs = brax_envs.training.wrap(brax_envs.get_environment("ant", backend="mjx"),
                                   episode_length=1000)
  rows = []
  for n in sizes:
    for name, env in (("hyperjax ant (source)", ours), ("brax ant (mjx)", None)):
      if env is None:
        r = _brax_throughput(theirs, n, steps)
      else:
        r = env_throughput(env, n, steps)
      r["env"] = name
      rows.append(r)
      log(f"env {name:24s} {n:6d} envs: {r['env_steps_per_s'] / 1e6:.3f}M steps/s "
          f"({r['ms_per_step']:.2f} ms/step, compile {r['compile_s']:.1f}s)")
  return rows


def _brax_throughput(env, num_envs, steps):
  """Brax's training wrappers are batched already (VmapWrapper inside)."""
  return _time_rollout(env.reset, env.step, env.action_size, num_envs, steps)


class _Reached(Exception):
  pass


class _ThresholdWatch:
  """A metrics 'writer' that remembers when the mean eval return first reached the threshold
  (any row: under the trainer's rule with final_eval_envs see ``final_reached``)."""

  def __init__(self, threshold, t0, stop=True):
    self.threshold, self.t0, self.stop = threshold, t0, stop
    self.reached = None
    self.curve = []

  def write(self, rows):
    steps = rows[0]["env_steps"]
    ret = float(np.mean([r["eval_return"] for r in rows]))
    self.curve.append((steps, ret, time.perf_counter() - self.t0))
    if self.reached is None and ret >= self.threshold:
      self.reached = dict(env_steps=steps, wall_s=time.perf_counter() - self.t0, eval_return=ret)
      if self.stop:
        raise _Reached()


def final_reached(curve, threshold):
  """Under the trainer's rule with final_eval_envs (only an evaluation over those episodes
  reaches a target): the last entry of ``curve`` (the final evaluation; a target check that
  reached the threshold is one) as a ``reached`` entry, or None below the threshold."""
  if not curve or not curve[-1][1] >= threshold:
    return None
  steps, ret, wall = curve[-1]
  return dict(env_steps=steps, wall_s=wall, eval_return=ret)


def measure_text(target_check, final_eval_envs, num_eval_envs, trace_cache=False, stop=True):
  """How our time to threshold was known, for the table's note: the trainer's own stop, or the
  rule applied to a finished run's rows (``stop`` False: a run without --target-return; None: a
  run whose config.json predates its record of the stopping options)."""
  flags = " ".join(([f"--target-check {target_check:g}"] if target_check is not None else [])
                   + ([f"--final-eval-envs {final_eval_envs}"] if final_eval_envs else []))
  row = f"row ({num_eval_envs} episodes, of params one eval episode old)"
  episodes = final_eval_envs or num_eval_envs
  if target_check is None and not final_eval_envs:
    how = f"the first {row} reaching the threshold"
  else:
    near = (f"within {target_check:,g} of the threshold" if target_check is not None
            else "reaching the threshold")
    how = (f"after a {row} {near} the params at the chunk's end are evaluated at once over "
           f"{episodes} episodes, and " + (f"only a {episodes}-episode evaluation reaches it"
                                           if final_eval_envs else "a row or such a check stops "
                                           "the run"))
  cache = ("; with `--trace-cache` (a repeated run loads its programs: a warm compile)"
           if trace_cache else "")
  if stop is None:
    return (f"read from a finished run (its config.json records no stopping options)"
            + (f" (`{flags}`)" if flags else "") + f": {how}{cache}")
  if not stop:
    return (f"read from a finished run without `--target-return`"
            + (f" (`{flags}`)" if flags else "") + f": {how}{cache}")
  return f"the trainer's own stop (`{f'--target-return {flags}'.rstrip()}`): {how}{cache}"


def bench_ours(preset, threshold, time_cap, seeds, log, env_name="ant", steps=None,
               target_check=None, final_eval_envs=0, trace_cache=None):
  """Wall-clock (compile included) and env steps until the mean eval return >= threshold, by the
  trainer's own measure: with ``target_check`` (its --target-check) a row within that of the
  threshold has the params at the chunk's end evaluated at once; with ``final_eval_envs`` that
  evaluation and the final one run over so many episodes, and only they count (a row reaching
  the threshold is checked, not taken). ``trace_cache``: a folder to load the programs from
  (and store them in), as `hyperjax pretrain --trace-cache` does: a repeated run's compile."""
  from hyperjax.commands import build_env
  from hyperjax.config import make_config
  from hyperjax.ddpg import make_actor_policy
  from hyperjax.runner import run_training, stack_hparams
  cfg = make_config(preset, env=env_name, steps=steps, final_eval_envs=final_eval_envs)
  cache = None
  if trace_cache:
    from hyperjax.tracecache import Cache
    cache = Cache(trace_cache)
  env = build_env(cfg)
  policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                             cfg.layer_norm)
  keys = jnp.stack([jax.random.PRNGKey(s) for s in range(seeds)])
  labels = [dict(method="pretrain", direction="any", seed=s) for s in range(seeds)]
  t0 = time.perf_counter()
  watch = _ThresholdWatch(threshold, t0, stop=False)
  # The trainer's own stop (--target-return): after the chunk that reached it (or the check
  # that did), then its final evaluation, whose row the watch also records.
  result = run_training(cfg, env, policy, keys, stack_hparams([cfg.hparams()] * seeds), {},
                        labels, writer=watch, quiet=True, time_limit_s=time_cap,
                        target_return=threshold, target_check=target_check, trace_cache=cache)
  # With final_eval_envs only an evaluation over those episodes counts: the run's last row.
  reached = final_reached(watch.curve, threshold) if cfg.final_eval_envs else watch.reached
  out = dict(trainer="hyperjax DDPG (twin critics)", preset=preset, seeds=seeds,
             threshold=threshold, reached=reached, curve=watch.curve,
             wall_s=time.perf_counter() - t0, compile_s=result.compile_s,
             target_check=target_check, final_eval_envs=cfg.final_eval_envs,
             measure=measure_text(target_check, cfg.final_eval_envs, cfg.num_eval_envs,
                                  bool(cache)))
  log(f"hyperjax {preset}: reached {reached} (cap {time_cap}s)")
  return out


def ours_from_run(run_dir, threshold, log):
  """The time-to-threshold entry of a finished ``hyperjax pretrain`` run (its metrics.csv):
  mean eval return over the run's seeds per eval point; ``wall_s`` counts from the start of
  ``run_training`` (compile included, Python and JAX start-up not). A run with final_eval_envs
  is judged as its trainer judged it: only the final evaluation (the last eval point; a target
  check that stopped the run is it) can reach the threshold, not a row."""
  from hyperjax.runio import read_config, read_metrics
  meta = read_config(run_dir)
  final_envs = int((meta.get("config") or {}).get("final_eval_envs") or 0)
  by_steps = {}
  for r in read_metrics(os.path.join(run_dir, "metrics.csv")):
    by_steps.setdefault(int(r["env_steps"]), []).append(r)
  curve, reached = [], None
  for steps in sorted(by_steps):
    rows = by_steps[steps]
    ret = float(np.mean([float(r["eval_return"]) for r in rows]))
    wall = max(float(r["wall_s"]) for r in rows)
    curve.append((steps, ret, wall))
    if reached is None and not final_envs and ret >= threshold:
      reached = dict(env_steps=steps, wall_s=wall, eval_return=ret)
  if final_envs:
    reached = final_reached(curve, threshold)
  seeds = len(meta.get("seeds", [])) or 1
  stopping = meta.get("stopping") or {}
  out = dict(trainer=f"hyperjax DDPG (twin critics), {seeds} seed(s) under vmap",
             preset=meta.get("preset"), seeds=seeds, threshold=threshold, reached=reached,
             curve=curve, wall_s=curve[-1][2] if curve else float("nan"), run=run_dir,
             final_eval_envs=final_envs, target_check=stopping.get("target_check"),
             measure=measure_text(stopping.get("target_check"), final_envs,
                                  int((meta.get("config") or {}).get("num_eval_envs") or 16),
                                  stop=(stopping.get("target_return") is not None
                                        if "stopping" in meta else None)))
  log(f"hyperjax run {run_dir}: reached {reached}; last eval {curve[-1] if curve else None}")
  return out


BRAX_PPO_ANT = dict(num_timesteps=50_000_000, num_evals=10, reward_scaling=10, episode_length=1000,
                    normalize_observations=True, action_repeat=1, unroll_length=5,
                    num_minibatches=32, num_updates_per_batch=4, discounting=0.97,
                    learning_rate=3e-4, entropy_cost=1e-2, num_envs=4096, batch_size=2048, seed=1)
# Brax's training notebook publishes no SAC setting for Ant; these are its SAC example settings
# (as used for its other locomotion tasks), with Ant's 1000-step episodes.
BRAX_SAC_ANT = dict(num_timesteps=10_000_000, num_evals=20, reward_scaling=10, episode_length=1000,
                    normalize_observations=True, action_repeat=1, discounting=0.97,
                    learning_rate=6e-4, num_envs=128, batch_size=512, grad_updates_per_step=64,
                    max_devices_per_host=1, max_replay_size=1_048_576, min_replay_size=8192, seed=1)


def _brax_jax_compat():
  """Brax 0.14.2's trainers call ``jax.device_put_replicated`` / ``device_put_sharded``, which
  jax 0.10+ removed; put back the drop-ins of JAX's pmap migration guide (a stacked copy per
  device, which ``pmap`` takes as its mapped axis)."""
  import jax.numpy as jnp
  try:
    jax.device_put_replicated
  except AttributeError:
    jax.device_put_replicated = lambda x, devices: jax.tree.map(
        lambda a: jnp.stack([jnp.asarray(a)] * len(devices)), x)
  try:
    jax.device_put_sharded
  except AttributeError:
    jax.device_put_sharded = lambda xs, devices: jax.tree.map(
        lambda *a: jnp.stack([jnp.asarray(v) for v in a]), *xs)


def bench_brax(agent, threshold, time_cap, log, tiny=False, steps=None):
  """Brax's own PPO or SAC on our source-task env: time and steps to the threshold.
  ``steps``: its env-step budget instead of the published one (``brax_budget``).
  ``tiny``: a few steps on the point task (CPU tests)."""
  _brax_jax_compat()
  from hyperjax.envs.ant import AntTask
  from hyperjax.envs.point import PointMass
  if agent == "ppo":
    from brax.training.agents.ppo.train import train as brax_train
    params = dict(BRAX_PPO_ANT)
  else:
    from brax.training.agents.sac.train import train as brax_train
    params = dict(BRAX_SAC_ANT)
  if tiny:
    params.update(num_timesteps=2048, num_evals=2, episode_length=20, num_envs=8, batch_size=8)
  params = brax_budget(params, steps)
  if tiny:
    if agent == "ppo":
      params.update(num_minibatches=2, unroll_length=2)
    else:
      params.update(min_replay_size=64, max_replay_size=4096, grad_updates_per_step=1)
  from brax.envs.base import Wrapper

  class KeepMetrics(Wrapper):
    """Brax's eval wrapper adds metrics at reset (``reward``) and needs every step to keep them."""

    def step(self, state, action):
      nstate = self.env.step(state, action)
      return nstate.replace(metrics={**state.metrics, **nstate.metrics})

  env = KeepMetrics(PointMass() if tiny else AntTask())
  t0 = time.perf_counter()
  watch = _ThresholdWatch(threshold, t0)

  def progress(num_steps, metrics):
    ret = float(metrics.get("eval/episode_reward", np.nan))
    watch.curve.append((int(num_steps), ret, time.perf_counter() - t0))
    # Each eval point as it comes: a run cut off before its end still shows its curve.
    log(f"brax {agent} eval: {int(num_steps)} env steps, return {ret:.1f}, "
        f"{watch.curve[-1][2]:.1f} s")
    if watch.reached is None and ret >= threshold:
      watch.reached = dict(env_steps=int(num_steps), wall_s=time.perf_counter() - t0,
                           eval_return=ret)
      raise _Reached()
    if time.perf_counter() - t0 > time_cap:
      raise _Reached()

  try:
    brax_train(environment=env, progress_fn=progress, **params)
  except _Reached:
    pass
  log(f"brax {agent}: reached {watch.reached} (cap {time_cap}s)")
  return dict(trainer=f"brax {agent}", params=params, threshold=threshold, reached=watch.reached,
              curve=watch.curve, wall_s=time.perf_counter() - t0)


def bench_seed_scaling(preset, counts, log, env_name="ant", chunks=3, on_rows=None):
  """Wall-clock per training chunk (compile excluded; the mean of the chunks after the first)
  for S seeds under vmap. ``on_rows(rows)`` is called after every seed count, so that a run cut
  off by a timeout keeps the counts it measured."""
  from hyperjax.commands import build_env
  from hyperjax.config import make_config
  from hyperjax.ddpg import make_actor_policy
  from hyperjax.runner import run_training, stack_hparams
  # Short episodes (100 steps) make a chunk 100 iterations: the per-iteration cost is what scales.
  base = make_config(preset, env=env_name)
  short = dict(episode_length=100, eval_every=100 * base.num_envs) if env_name == "ant" else {}
  base = make_config(preset, env=env_name, **short)
  steps = (base.warmup_iters + chunks * base.iters_per_chunk) * base.num_envs
  cfg = make_config(preset, env=env_name, steps=steps, **short)
  env = build_env(cfg)
  policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                             cfg.layer_norm)
  rows = []
  for seeds in counts:
    keys = jnp.stack([jax.random.PRNGKey(s) for s in range(seeds)])
    labels = [dict(method="pretrain", direction="any", seed=s) for s in range(seeds)]
    watch = _ThresholdWatch(float("inf"), time.perf_counter(), stop=False)
    result = run_training(cfg, env, policy, keys, stack_hparams([cfg.hparams()] * seeds), {},
                          labels, writer=watch, quiet=True)
    chunk_times = np.diff([t for _, _, t in watch.curve[:chunks]]) if chunks > 1 else []
    per_chunk = float(np.mean(chunk_times)) if len(chunk_times) else float("nan")
    chunk_gb = result.memory.get("peak_bytes", float("nan")) / 2**30
    rows.append(dict(seeds=seeds, chunk_s=per_chunk, compile_s=result.compile_s,
                     wall_s=result.wall_s, chunk_memory_gb=chunk_gb,
                     buffer_gb=seeds * _buffer_bytes(cfg, env) / 2**30,
                     peak_memory_gb=peak_memory_gb()))
    rows[-1]["ratio_to_1"] = per_chunk / rows[0]["chunk_s"]
    log(f"seed scaling: {seeds} seeds: {per_chunk:.2f}s per chunk "
        f"({rows[-1]['ratio_to_1']:.2f}x {counts[0]} seed(s)), compile {result.compile_s:.1f}s, "
        f"chunk program {chunk_gb:.2f} GiB")
    result = None   # frees this count's training state (its replay buffers) before the next
    if on_rows is not None:
      on_rows(rows)
  return rows


def _buffer_bytes(cfg, env) -> int:
  """Bytes of one seed's replay buffer, from the shapes ``hyperjax.buffer`` allocates."""
  from hyperjax.buffer import make_buffer
  buffer = make_buffer(cfg.buffer_size, cfg.num_envs, env.observation_size, env.action_size,
                       cfg.batch_size, cfg.n_step)
  return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(jax.eval_shape(buffer.init).data))


def bench_determinism(preset, log, env_name="ant", steps=None):
  """Two runs of one compiled ``train`` with the same seed and config: bitwise equal or not.

  XLA_FLAGS (e.g. ``--xla_gpu_deterministic_ops=true``) are read at start-up, so compare
  settings by running this part in separate processes."""
  from hyperjax.commands import build_env
  from hyperjax.config import make_config
  from hyperjax.ddpg import make_actor_policy
  from hyperjax.train import make_train
  cfg = make_config(preset, env=env_name, steps=steps)
  env = build_env(cfg)
  policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                             cfg.layer_norm)
  train = jax.jit(make_train(cfg, env, policy).train)
  key, hp = jax.random.PRNGKey(7), cfg.hparams()
  t = time.perf_counter()
  runs = [jax.device_get(train(key, hp, {})) for _ in range(2)]
  wall = time.perf_counter() - t
  trees = [(r[0].learner.policy, r[0].learner.critic) for r in runs]
  leaves = list(zip(jax.tree.leaves(trees[0]), jax.tree.leaves(trees[1])))
  equal = all(np.array_equal(a, b) for a, b in leaves)
  max_diff = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) for a, b in leaves)
  returns = [float(r[1]["final"]["eval_return"]) for r in runs]
  out = dict(env=env_name, preset=preset, env_steps=cfg.total_steps, bitwise_equal=equal,
             max_abs_param_diff=max_diff, final_eval_returns=returns,
             xla_flags=os.environ.get("XLA_FLAGS", ""), wall_s=wall)
  log(f"determinism ({env_name}, {preset}, XLA_FLAGS={out['xla_flags']!r}): bitwise equal "
      f"{equal}, max |param diff| {max_diff:.3g}, final eval returns {returns}")
  return out


def return_at(curve, t):
  """The eval return last known at wall second ``t`` (a curve is (env steps, return, wall s)
  in order); None before its first eval."""
  known = [c[1] for c in curve if c[2] <= t]
  return known[-1] if known else None


WALL_CLOCK_STEPS = (1, 2, 5, 10, 15, 20, 30, 60, 120, 300, 600, 1800, 3600)


def wall_clock_times(curves):
  """The table's columns: every ``step`` seconds until the last eval of any curve is covered,
  ``step`` the first of ``WALL_CLOCK_STEPS`` that needs at most 8 columns."""
  horizon = max((c[-1][2] for c in curves if c), default=0.0)
  if horizon <= 0:
    return []
  step = next((s for s in WALL_CLOCK_STEPS if horizon / s <= 8), math.ceil(horizon / 8))
  return [float(step * k) for k in range(1, math.ceil(horizon / step) + 1)]


def _wall_clock_cell(curve, t, step):
  """'-' before the first eval; 'ended' once the run ended before the previous column."""
  if curve and t - step >= curve[-1][2]:
    return "ended"
  value = return_at(curve, t)
  return "-" if value is None else f"{value:.0f}"


def _trainer_rows(results):
  return [results[k] for k in ("ours", "brax_ppo", "brax_sac") if k in results]


def write_figure(results, path):
  """Eval return against wall-clock seconds (compile included) of every trainer benched, with the
  threshold: the comparison at equal time when not all reach it. Returns the path."""
  from hyperjax.figures import _pyplot
  plt = _pyplot()
  fig, ax = plt.subplots(figsize=(6.4, 4.0))
  for r in _trainer_rows(results):
    if r["curve"]:
      ax.plot([c[2] for c in r["curve"]], [c[1] for c in r["curve"]], marker=".", label=r["trainer"])
  threshold = next((r["threshold"] for r in _trainer_rows(results)), None)
  if threshold is not None:
    ax.axhline(threshold, color="gray", linestyle="--", linewidth=1, label=f"{threshold:g}")
  info = results["info"]
  ax.set_xlabel("wall-clock s (compilation included)")
  ax.set_ylabel("mean eval return")
  ax.set_title(f"{info['device']}, {info['date']}", fontsize=10)
  ax.grid(alpha=0.3)
  ax.legend(fontsize=8, loc="lower right")
  fig.tight_layout()
  fig.savefig(path, dpi=120)
  plt.close(fig)
  return path


def write_markdown(results, path):
  info = results["info"]
  lines = [f"Card: {info['device']}; jax {info['jax']}; {info['date']}; command: `{info['command']}`", ""]
  if "env" in results:
    lines += ["| env | envs | env steps/s | ms per step |", "|---|---:|---:|---:|"]
    lines += [f"| {r['env']} | {r['num_envs']} | {r['env_steps_per_s'] / 1e6:.3f}M | "
              f"{r['ms_per_step']:.2f} |" for r in results["env"]]
    lines.append("")
  tt = [results[k] for k in ("ours", "brax_ppo", "brax_sac") if k in results]
  if tt:
    lines += ["| trainer | time to threshold (s, compile incl.) | env steps | best eval return |",
              "|---|---:|---:|---:|"]
    for r in tt:
      best = max((c[1] for c in r["curve"] if c[1] == c[1]), default=float("nan"))
      reached = r["reached"]
      lines.append(f"| {r['trainer']} | {reached['wall_s']:.1f} | {reached['env_steps']:,} | "
                   f"{best:.0f} |" if reached else
                   f"| {r['trainer']} | not reached in {r['wall_s']:.0f} s | - | {best:.0f} |")
    lines.append("")
    if results.get("ours", {}).get("measure"):
      lines += [f"hyperjax's time to threshold: {results['ours']['measure']}.", ""]
    times = wall_clock_times([r["curve"] for r in tt])
    if times:   # the same runs at equal wall-clock: what each had reached by then
      lines += ["| eval return known at (wall s, compile incl.) | "
                + " | ".join(f"{t:g}" for t in times) + " |",
                "|---|" + "---:|" * len(times)]
      for r in tt:
        lines.append(f"| {r['trainer']} | "
                     + " | ".join(_wall_clock_cell(r["curve"], t, times[0]) for t in times) + " |")
      lines.append("")
  if "seeds" in results:
    lines += ["| seeds | s per chunk | ratio to 1 seed | compile (s) | chunk program memory (GiB) "
              "| of it replay buffers (GiB) | process peak so far (GiB) |",
              "|---:|---:|---:|---:|---:|---:|---:|"]
    gib = lambda v: "-" if v is None or v != v else f"{v:.2f}"
    lines += [f"| {r['seeds']} | {r['chunk_s']:.2f} | {r['ratio_to_1']:.2f} | {r['compile_s']:.1f} | "
              f"{gib(r.get('chunk_memory_gb'))} | {gib(r.get('buffer_gb'))} | "
              f"{gib(r['peak_memory_gb'])} |" for r in results["seeds"]]
  if "determinism" in results:
    r = results["determinism"]
    lines += ["", f"Determinism ({r['env']}, preset {r['preset']}, {r['env_steps']:,} env steps, "
              f"XLA_FLAGS={r['xla_flags']!r}): two runs with one seed bitwise equal: "
              f"{r['bitwise_equal']}; max |param diff| {r['max_abs_param_diff']:.3g}; final eval "
              f"returns {r['final_eval_returns']}"]
  with open(path, "w") as f:
    f.write("\n".join(lines) + "\n")
  return "\n".join(lines)


BLOCK_BEGIN = "<!-- make bench: begin (bench.py rewrites this block; edit outside it) -->"
BLOCK_END = "<!-- make bench: end -->"


def _read_block(path: str):
  """(text, begin, end) of ``path``'s `make bench` block (-1, -1 without one); a broken block
  is a one-line error (checked before a benchmark runs, so a long run is not lost to it)."""
  text = open(path).read() if os.path.exists(path) else "# Benchmarks\n\n"
  begin, end = text.find(BLOCK_BEGIN), text.find(BLOCK_END)
  if (begin < 0) != (end < 0) or end < begin or text.count(BLOCK_BEGIN) > 1:
    raise SystemExit(f"bench.py: {path} has a broken `make bench` block (markers missing, "
                     f"repeated or out of order); fix or remove it")
  return text, begin, end


def update_benchmarks_md(table: str, path: str) -> None:
  """Puts ``table`` (``write_markdown``'s text: card, jax, date and command first) into the
  marked block of ``path``, replacing the block's earlier content; without the block yet, adds
  it before the file's first ``## `` section (a new file: under a ``# Benchmarks`` title)."""
  block = "\n".join([BLOCK_BEGIN, "## The latest `make bench` run", "", table.rstrip("\n"),
                     BLOCK_END])
  text, begin, end = _read_block(path)
  if begin >= 0:
    text = text[:begin] + block + text[end + len(BLOCK_END):]
  else:
    at = text.find("\n## ")
    text = (text.rstrip("\n") + "\n\n" + block + "\n" if at < 0 else
            text[:at + 1] + block + "\n\n" + text[at + 1:])
  tmp = path + ".tmp"
  with open(tmp, "w") as f:
    f.write(text)
  os.replace(tmp, path)


PARTS = ("env", "train", "brax", "ppo", "sac", "seeds", "det")


def parse_parts(text: str) -> list:
  """``"train,brax"`` -> the parts to run, in order; ``brax`` is ``ppo`` and ``sac``."""
  parts = [t.strip() for t in text.split(",") if t.strip()]
  bad = [t for t in parts if t not in PARTS]
  if bad or not parts:
    raise SystemExit(f"bench.py: --parts wants a comma list of {', '.join(PARTS)}, got {text!r}")
  out = []
  for t in parts:
    for part in (("ppo", "sac") if t == "brax" else (t,)):
      if part not in out:
        out.append(part)
  return out


def parse_caps(text: str, default, flag: str = "--brax-caps", unit: str = "SECONDS",
               kind=float) -> dict:
  """``"ppo:300,sac:150"`` -> {"ppo": 300.0, "sac": 150.0}; agents not named get ``default``.
  ``kind=int`` (``--brax-steps``): whole numbers only."""
  caps = {"ppo": default, "sac": default}
  for item in filter(None, (t.strip() for t in text.split(","))):
    agent, sep, value = item.partition(":")
    try:
      number = kind(value)
    except ValueError:
      number = float("nan")
    if not sep or agent not in caps or not number > 0:
      raise SystemExit(f"bench.py: {flag} wants AGENT:{unit} with AGENT ppo or sac and "
                       f"{unit} > 0, got {item!r}")
    caps[agent] = number
  return caps


def brax_budget(params: dict, steps) -> dict:
  """``params`` with ``num_timesteps=steps`` (None: unchanged) and ``num_evals`` scaled with it,
  so that evaluations stay as far apart in env steps as in the published setting (the time to
  the threshold is read at evaluations)."""
  if steps is None:
    return dict(params)
  evals = max(2, round(params["num_evals"] * steps / params["num_timesteps"]))
  return dict(params, num_timesteps=int(steps), num_evals=evals)


def positive_counts(text: str, option: str) -> list[int]:
  """``--env-sizes``, ``--seed-counts``: a comma list of positive integers, else a one-line exit."""
  try:
    counts = [int(s) for s in text.split(",")]
  except ValueError:
    counts = []
  if not counts or min(counts) <= 0:
    raise SystemExit(f"bench.py: {option} wants a comma list of positive integers, got {text!r}")
  return counts


def check_args(args) -> None:
  """The options a run would trip over only later (a traceback after minutes, or a run that can
  never end well), refused before anything runs: one line, exit 1."""
  from hyperjax.config import PRESETS
  positive_counts(args.env_sizes, "--env-sizes")
  positive_counts(args.seed_counts, "--seed-counts")
  if not math.isfinite(args.threshold):
    raise SystemExit(f"bench.py: --threshold wants a finite return, got {args.threshold}")
  if not (math.isfinite(args.time_cap) and args.time_cap > 0):
    raise SystemExit(f"bench.py: --time-cap wants a positive number of seconds, got "
                     f"{args.time_cap}")
  if args.env_steps <= 0:
    raise SystemExit(f"bench.py: --env-steps wants a positive integer, got {args.env_steps}")
  if args.preset not in PRESETS:
    raise SystemExit(f"bench.py: --preset wants one of {', '.join(PRESETS)}, got {args.preset!r}")
  args.target_check = parse_target_check(args.target_check)
  from hyperjax.config import MAX_FINAL_EVAL_ENVS
  if not 0 <= args.final_eval_envs <= MAX_FINAL_EVAL_ENVS:
    raise SystemExit(f"bench.py: --final-eval-envs wants an integer from 0 to "
                     f"{MAX_FINAL_EVAL_ENVS}, got {args.final_eval_envs}")
  if args.trace_cache:
    from hyperjax.cli import UsageError, _check_cache_dir
    try:
      args.trace_cache = _check_cache_dir("--trace-cache", args.trace_cache)
    except UsageError as e:
      raise SystemExit(f"bench.py: {e}") from None


def parse_target_check(text) -> float | None:
  """--target-check's value: a finite margin >= 0, or None for 'off'."""
  if str(text).strip().lower() == "off":
    return None
  try:
    value = float(text)
  except ValueError:
    value = float("nan")
  if not (math.isfinite(value) and value >= 0):
    raise SystemExit(f"bench.py: --target-check wants a finite margin >= 0 or 'off', got "
                     f"{text!r}")
  return value


def _make_out(path: str) -> None:
  from hyperjax.runio import make_dirs
  try:
    make_dirs(path, "output folder")
  except ValueError as e:
    raise SystemExit(f"bench.py: {e}") from None


def main(argv=None):
  p = argparse.ArgumentParser(description="hyperjax benchmarks")
  p.add_argument("--out", default=os.path.join("runs", "bench"))
  p.add_argument("--tiny", action="store_true", help="CPU smoke version (tests)")
  p.add_argument("--parts", default="env,train,brax,seeds,det",
                 help="comma list of: env,train,brax (ppo and sac),ppo,sac,seeds,det "
                      "(determinism)")
  p.add_argument("--threshold", type=float, default=6000.0)
  p.add_argument("--time-cap", type=float, default=600.0, help="seconds per time-to-threshold run")
  p.add_argument("--brax-caps", default="", metavar="AGENT:S,...",
                 help="per-agent time caps of the brax part, e.g. ppo:300,sac:150 (default: "
                      "--time-cap for both)")
  p.add_argument("--brax-steps", default="", metavar="AGENT:N,...",
                 help="per-agent env-step budgets instead of the published ones (50M for PPO, "
                      "10M for SAC), e.g. ppo:300000000; evaluations stay as far apart")
  p.add_argument("--preset", default="fast")
  p.add_argument("--target-check", default="1000", metavar="D|off",
                 help="the train part: after a row within D of the threshold, evaluate the params "
                      "at the chunk's end at once and stop if they reach it, as `hyperjax "
                      "pretrain --target-check D` does ('off': no checks; default 1000)")
  p.add_argument("--final-eval-envs", type=int, default=256, metavar="N",
                 help="the train part: episodes of its final evaluation and of each check; with "
                      "N > 0 only an N-episode evaluation reaches the threshold, as in `hyperjax "
                      "pretrain --final-eval-envs N` (0: the 16-episode rows count; default 256)")
  p.add_argument("--trace-cache", default=None, metavar="DIR",
                 help="the train part: load its programs from DIR (storing them there the first "
                      "time), as `hyperjax pretrain --trace-cache DIR`: a repeated run's "
                      "compile (default: traced and compiled in the run)")
  p.add_argument("--ours-run", default=None, metavar="RUN_DIR",
                 help="take our time-to-threshold from this finished pretrain run (instead of "
                      "the `train` part)")
  p.add_argument("--env-sizes", default="256,1024,4096,16384,32768")
  p.add_argument("--env-steps", type=int, default=100)
  p.add_argument("--seed-counts", default="1,4,8,16", help="seed counts of the seed-scaling part")
  p.add_argument("--benchmarks-md", default=None, metavar="FILE",
                 help="also put the table into the `make bench` block of FILE ('off': no; "
                      "default: the repository's BENCHMARKS.md, off with --tiny)")
  p.add_argument("--from-json", default=None, metavar="BENCH_JSON",
                 help="run nothing: write the table of this bench.json (e.g. one a GPU run "
                      "returned) to --out's bench.md (and bench.png) and to --benchmarks-md")
  args = p.parse_args(argv)
  md_path = args.benchmarks_md
  if md_path is None:
    md_path = "off" if args.tiny else os.path.join(
        os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "BENCHMARKS.md")
  md_path = None if md_path == "off" else md_path
  if md_path:
    _read_block(md_path)   # a broken block fails now, not after the benchmark
  if args.from_json is not None:
    try:
      with open(args.from_json) as f:
        results = json.load(f)
      results["info"]["device"]
    except (OSError, ValueError, KeyError, TypeError) as e:
      raise SystemExit(f"bench.py: --from-json {args.from_json} is not a bench.json: {e}")
    _make_out(args.out)
    table = write_markdown(results, os.path.join(args.out, "bench.md"))
    if any(r["curve"] for r in _trainer_rows(results)):
      write_figure(results, os.path.join(args.out, "bench.png"))
    if md_path:
      update_benchmarks_md(table, md_path)
    print(table)
    return 0
  caps = parse_caps(args.brax_caps, float(args.time_cap))   # bad caps fail before anything runs
  budgets = parse_caps(args.brax_steps, None, "--brax-steps", "STEPS", int)
  parts = parse_parts(args.parts)
  check_args(args)
  from hyperjax.cli import use_default_xla_flags
  use_default_xla_flags()   # the CLI's compiler flags, for every trainer here (before JAX starts)
  _make_out(args.out)
  log = lambda s: (print(s), sys.stdout.flush())
  info = dict(date=datetime.date.today().isoformat(), jax=jax.__version__,
              device=jax.devices()[0].device_kind, backend=jax.default_backend(),
              command=" ".join(sys.argv), xla_flags=os.environ.get("XLA_FLAGS", ""))
  log(f"bench on {info['device']} (jax {info['jax']}, {info['date']})")
  results = dict(info=info)

  def save():   # after every part, so that a run cut short keeps what it measured
    results["peak_memory_gb"] = peak_memory_gb()
    with open(os.path.join(args.out, "bench.json"), "w") as f:
      json.dump(results, f, indent=2, default=float)
    write_markdown(results, os.path.join(args.out, "bench.md"))
    if any(r["curve"] for r in _trainer_rows(results)):
      write_figure(results, os.path.join(args.out, "bench.png"))

  if "env" in parts:
    sizes = [8] if args.tiny else positive_counts(args.env_sizes, "--env-sizes")
    results["env"] = bench_envs(sizes, 5 if args.tiny else args.env_steps, log)
    save()
  env_name, preset = ("point", "smoke") if args.tiny else ("ant", args.preset)
  threshold = 100.0 if args.tiny else args.threshold
  if "det" in parts:
    results["determinism"] = bench_determinism("smoke", log, env_name)
    save()
  if args.ours_run:
    results["ours"] = ours_from_run(args.ours_run, threshold, log)
    save()
  elif "train" in parts:
    results["ours"] = bench_ours(preset, threshold, args.time_cap, 1, log, env_name,
                                 target_check=args.target_check,
                                 final_eval_envs=args.final_eval_envs,
                                 trace_cache=args.trace_cache)
    save()
  for agent in ("ppo", "sac"):
    if agent in parts:
      results[f"brax_{agent}"] = bench_brax(agent, threshold, caps[agent], log, tiny=args.tiny,
                                             steps=budgets[agent])
      save()
  if "seeds" in parts:
    def save_seed_rows(rows):
      results["seeds"] = rows
      save()
    bench_seed_scaling(
        preset, [1, 2] if args.tiny else positive_counts(args.seed_counts, "--seed-counts"), log,
        env_name, on_rows=save_seed_rows)
  save()
  table = write_markdown(results, os.path.join(args.out, "bench.md"))
  if md_path:
    update_benchmarks_md(table, md_path)
  log(f"wrote {args.out}/bench.json and {args.out}/bench.md"
      + (f", and the `make bench` block of {md_path}" if md_path else ""))
  log(table)
  return 0


if __name__ == "__main__":
  sys.exit(main())
