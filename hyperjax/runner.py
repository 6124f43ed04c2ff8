"""The host loop: drives the trainer's jitted, vmapped ``chunk`` function between evaluations
for live progress, metrics.csv/TensorBoard rows and the non-finite guard. It computes exactly what
``jax.jit(jax.vmap(trainer.train))`` computes (tested), one chunk per call.

The batch axis is flat: element b is one (direction, seed) pair with its own PRNG key, traced
hyperparameters (the task vector among them) and, for transfer, its own frozen LLP.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from hyperjax.train import chunk_start_steps, make_train


class NonFiniteError(RuntimeError):
  """A loss or parameter became NaN/Inf."""


@dataclasses.dataclass
class RunResult:
  state: object
  rows: list
  final: dict
  wall_s: float
  compile_s: float
  memory: dict = dataclasses.field(default_factory=dict)   # of the chunk: ``program_memory``


def stack_hparams(hps: Sequence) -> object:
  return jax.tree.map(lambda *xs: jnp.stack(xs), *hps)


def _fmt_memory(memory: dict) -> str:
  if not memory.get("peak_bytes"):
    return ""
  return f", chunk needs {memory['peak_bytes'] / 2**30:.2f} GiB of device memory"


def _fmt_steps(n: float) -> str:
  return f"{n / 1e6:.2f}M" if n >= 1e6 else f"{n / 1e3:.1f}k"


PROGRAMS = ("init", "warmup", "chunk", "evaluate")


@dataclasses.dataclass
class Programs:
  """A batch of runs' compiled programs and (device-placed) inputs, ready for ``run_training``.

  A ``Compiler`` builds several of these at once: a transfer run compiles every method's
  programs before the first method starts, all concurrently, and ``run_training`` then starts
  at once."""
  keys: object
  hparams: object
  frozen: object
  state_shape: object     # the TrainState's tree of jax.ShapeDtypeStruct
  compiled: dict          # name -> jax.stages.Compiled
  compile_s: float = 0.0  # wall-clock of the compile phase that built these (tracing included)
  memory: dict = dataclasses.field(default_factory=dict)
  from_trace_cache: tuple = ()   # the names of those loaded from a trace cache, not traced


def lower_programs(cfg, env, policy, keys, hparams, frozen, names: Sequence[str] = PROGRAMS,
                   on_lowered: Callable | None = None,
                   trace_cache=None) -> tuple[Programs, dict]:
  """Traces and lowers the batched programs in this thread; returns the Programs (not compiled
  yet) and ``{name: Lowered}``. ``on_lowered(programs, name, lowered)`` is called as each one is
  lowered (a ``Compiler`` starts compiling it while the next is traced).

  ``trace_cache``: a ``tracecache.Cache`` to load the programs from, exported, where an earlier
  run stored them (and to store them in otherwise), instead of tracing them. Only where ``env``
  and ``policy`` follow from ``cfg`` alone, as in pretraining (the cache's key holds the config,
  not them); one device only (several: traced as without it)."""
  from hyperjax import sharding
  trainer = make_train(cfg, env, policy)
  # Several devices: the batch axis (seeds x directions) is split across them with a Mesh and
  # NamedSharding; the same code runs on one device unchanged.
  mesh = sharding.make_mesh()
  if mesh.devices.size > 1:
    sharding.check_batch_size(keys.shape[0], mesh)
    keys, hparams, frozen = sharding.shard_batch((keys, hparams, frozen), mesh, in_axes=0)
    batched_jit = lambda fn, donate=(): sharding.sharded_jit(fn, mesh, 0, donate)
  else:
    batched_jit = lambda fn, donate=(): jax.jit(jax.vmap(fn), donate_argnums=donate)

  # The chunk runs inside a length-1 lax.scan, as in ``trainer.train``, so that XLA compiles the
  # same loop body in both paths.
  def one_chunk(state, hp, frozen):
    state, metrics = jax.lax.scan(lambda s, _: trainer.chunk(s, hp, frozen), state, None, length=1)
    return state, jax.tree.map(lambda x: x[0], metrics)

  jits = dict(init=batched_jit(trainer.init), warmup=batched_jit(trainer.warmup, 0),
              chunk=batched_jit(one_chunk, 0), evaluate=batched_jit(trainer.evaluate))
  cached = {}   # name -> (tracecache.Lowered, whether it came from the cache)
  if trace_cache is not None and mesh.devices.size == 1:
    fns = dict(init=(trainer.init, ()), warmup=(trainer.warmup, (0,)), chunk=(one_chunk, (0,)),
               evaluate=(trainer.evaluate, ()))

    def from_cache(name, args):
      fn, donate = fns[name]
      lowered, hit = trace_cache.lower(cfg, name, jax.vmap(fn), args, donate,
                                       key_args=(keys, hparams, frozen))
      if lowered is not None:
        cached[name] = (lowered, hit)
      return lowered

    from_cache("init", (keys, hparams, frozen))   # its output shapes are the TrainState's
  state = (cached["init"][0].out_shape if cached
           else jax.eval_shape(jits["init"], keys, hparams, frozen))
  programs = Programs(keys, hparams, frozen, state, {})
  lowered = {}
  # The chunk first: the longest compile starts earliest.
  for name in sorted(names, key=lambda n: n != "chunk"):
    args = (keys, hparams, frozen) if name == "init" else (state, hparams, frozen)
    if cached and name not in cached:
      from_cache(name, args)
    lowered[name] = cached[name][0] if name in cached else jits[name].lower(*args)
    if on_lowered is not None:
      on_lowered(programs, name, lowered[name])
  programs.from_trace_cache = tuple(n for n in names if n in cached and cached[n][1])
  return programs, lowered


def program_memory(compiled) -> dict:
  """Device memory of one compiled program from XLA's buffer assignment, in bytes: its inputs,
  outputs, temporaries, and the peak (inputs + outputs - donated aliases + temporaries)."""
  try:
    m = compiled.memory_analysis()
  except Exception:   # a backend without buffer statistics
    return {}
  if m is None:
    return {}
  peak = (m.argument_size_in_bytes + m.output_size_in_bytes - m.alias_size_in_bytes
          + m.temp_size_in_bytes)
  return dict(argument_bytes=int(m.argument_size_in_bytes), output_bytes=int(m.output_size_in_bytes),
              alias_bytes=int(m.alias_size_in_bytes), temp_bytes=int(m.temp_size_in_bytes),
              peak_bytes=int(peak))


class Compiler:
  """Builds the Programs of several batches of runs at once. Each program is traced and lowered
  in the calling thread (tracing holds Python's GIL) and compiled in a worker thread as soon as
  it is lowered (XLA releases the GIL while it compiles), so that the programs compile
  concurrently with each other and with the tracing of the next.

      compiler = Compiler()
      a = compiler.add(cfg_a, env, policy_a, keys, hps, frozen)
      b = compiler.add(cfg_b, env, policy_b, keys, hps, frozen)
      compiler.finish()   # a.compiled, b.compiled are ready

  ``compiler_options`` go to XLA for every program compiled here, as ``jax.jit``'s own
  (``{"xla_backend_optimization_level": 1}``, say); XLA rejects an unknown one when it
  compiles. ``on_lowered(name, lowered)``, where given, sees each program as it is lowered,
  before it compiles (``experiments/eval_programs.py`` counts its dots by precision).
  """

  def __init__(self, max_workers: int | None = None, compiler_options: dict | None = None,
               on_lowered: Callable | None = None):
    # XLA's compiler is itself multi-threaded: about one compile per two cores. On this
    # project's 2-core CPU one worker (tracing overlapping one compile) was fastest: 44.1 s for
    # the cpu preset's four programs, against 48.9 s one after the other and 50.3 s with 8.
    if max_workers is None:
      max_workers = max(1, min(8, (os.cpu_count() or 2) // 2))
    self._t0 = time.perf_counter()
    self._pool = ThreadPoolExecutor(max_workers=max_workers)
    self._options = dict(compiler_options) if compiler_options else None
    self._on_lowered = on_lowered
    self._jobs = []
    self._batches = []

  def _submit(self, programs, name, lowered):
    if self._on_lowered is not None:
      self._on_lowered(name, lowered)
    compile_ = functools.partial(lowered.compile, compiler_options=self._options)
    self._jobs.append((programs, name, self._pool.submit(compile_)))

  def add(self, cfg, env, policy, keys, hparams, frozen,
          names: Sequence[str] = PROGRAMS, trace_cache=None) -> Programs:
    programs, _ = lower_programs(cfg, env, policy, keys, hparams, frozen, names, self._submit,
                                 trace_cache)
    self._batches.append(programs)
    return programs

  def finish(self) -> list[Programs]:
    """Waits for every compile; fills in each Programs' ``compiled``, ``compile_s`` (the whole
    phase's wall-clock, from this Compiler's creation) and ``memory`` (of its chunk, the
    program that holds the training state)."""
    try:
      for programs, name, future in self._jobs:
        programs.compiled[name] = future.result()
    finally:
      self._pool.shutdown(wait=True)
    wall = time.perf_counter() - self._t0
    for programs in self._batches:
      programs.compile_s = wall
      if "chunk" in programs.compiled:
        programs.memory = program_memory(programs.compiled["chunk"])
    return self._batches


def prepare(cfg, env, policy, keys, hparams, frozen, names: Sequence[str] = PROGRAMS,
            compiler_options: dict | None = None, trace_cache=None) -> Programs:
  """One batch of runs' programs, compiled (concurrently, with ``compiler_options``: see
  ``Compiler``; loaded from ``trace_cache`` where it holds them: see ``lower_programs``)."""
  compiler = Compiler(compiler_options=compiler_options)
  programs = compiler.add(cfg, env, policy, keys, hparams, frozen, names, trace_cache)
  compiler.finish()
  return programs


def run_training(cfg, env, policy, keys, hparams, frozen, labels: Sequence[dict], *,
                 writer=None, quiet: bool = False, title: str = "train",
                 on_chunk: Callable | None = None, log=print,
                 time_limit_s: float | None = None, target_return: float | None = None,
                 target_check: float | None = None,
                 ckpt_dir: str | None = None, ckpt_every: int = 0, resume: bool = False,
                 programs: Programs | None = None, trace_cache=None) -> RunResult:
  """Runs init, warm-up, ``num_chunks`` chunks and the final evaluation for a batch of runs.

  Args:
    keys: (B, 2) PRNG keys. hparams: HParams with leading axis B. frozen: tree with leading axis
      B (or {}). labels: B dicts with ``method``, ``direction``, ``seed`` for the metric rows.
    on_chunk: called as ``on_chunk(chunk_index, state)`` after each chunk.
    time_limit_s: stop after the first chunk that ends past this wall-clock budget (compile
      included, unless ``programs`` were compiled beforehand); the final evaluation still runs
      and the rows say how far the run got.
    target_return: stop after the first chunk whose evaluation (of the params at the chunk's
      start) has a mean return over the runs of at least this; the final evaluation still runs.
      With ``cfg.final_eval_envs`` a row reaching it does not stop the run: it is checked (as
      with ``target_check``, a margin of 0 when that is None), so only an evaluation over the
      final evaluation's episodes stops it.
    target_check: with ``target_return``, after a chunk whose evaluation's mean is within this
      of the target (>= target_return - target_check) but below it, evaluate the params at the
      chunk's end at once with the final evaluation's program and stop if that reaches the
      target (it is then the final evaluation). A chunk's row scores the params of
      ``eval_groups`` chunks before (an eval episode's length of training; ~15 s with the fast
      preset on a GPU), so a run can know the target is reached sooner; a check that falls short
      changes nothing in the run (the program reads the state) and costs one episode of the eval
      envs (it is the final evaluation if the time limit stops the run after it). None: no
      checks.
    ckpt_dir, ckpt_every: save the whole training state every ``ckpt_every`` chunks (0: never).
    resume: continue from the newest complete checkpoint in ``ckpt_dir`` (if any); metrics.csv
      is cut back to what it held at that checkpoint, so the finished run's rows and params are
      those of an uninterrupted run (bitwise on the CPU).
    programs: this batch's programs from ``prepare`` or a ``Compiler`` (compiled beforehand,
      e.g. alongside another method's); None compiles them here. The wall-clock in the rows
      counts from this call.
    trace_cache: where ``programs`` is None, a ``tracecache.Cache`` to load them from (see
      ``lower_programs``).

  Raises:
    NonFiniteError: a loss or parameter became non-finite (message names step and quantity).
  """
  from hyperjax import checkpoint
  t0 = time.perf_counter()
  ahead = programs is not None
  if programs is None:
    programs = prepare(cfg, env, policy, keys, hparams, frozen, trace_cache=trace_cache)
  keys, hparams, frozen = programs.keys, programs.hparams, programs.frozen
  init, warmup = programs.compiled["init"], programs.compiled["warmup"]
  chunk_compiled, evaluate = programs.compiled["chunk"], programs.compiled["evaluate"]
  compile_s = programs.compile_s

  start_chunk, wall_offset = 0, 0.0
  restored = checkpoint.latest_state(ckpt_dir) if (resume and ckpt_dir) else None
  if restored is not None:
    state, progress = checkpoint.load_state(restored, programs.state_shape)
    start_chunk, wall_offset = progress["chunks_done"], progress["wall_s"]
    if writer is not None:
      writer.truncate(progress["metrics_bytes"])
    if not quiet:
      log(f"[{title}] resumed from {restored} after chunk {start_chunk}/{cfg.num_chunks}")
  else:
    state = unalias(init(keys, hparams, frozen), (keys, hparams, frozen))
  if restored is None:
    state = warmup(state, hparams, frozen)
  groups = cfg.eval_groups
  end_steps = chunk_start_steps(cfg, start_chunk)   # the training envs' steps so far
  total = cfg.total_steps
  rows = []
  batch = len(labels)
  if not quiet:
    log(f"[{title}] {batch} run(s) in one program: {cfg.num_chunks} chunks x "
        f"{cfg.iters_per_chunk} iterations x {cfg.num_envs} envs = {_fmt_steps(total)} env steps "
        f"each{_fmt_groups(groups)}{_fmt_final(cfg)}; programs compiled "
        f"{'beforehand, with the others, ' if ahead else ''}in "
        f"{compile_s:.1f}s{_fmt_cached(programs)}{_fmt_memory(programs.memory)}")
  t_loop = time.perf_counter()
  final = None   # the final evaluation, when a target check gave it
  # With final_eval_envs the target is judged by its N episodes alone: a row reaching it (its
  # num_eval_envs episodes) is checked, as one within target_check of it is.
  margin = 0.0 if target_check is None and cfg.final_eval_envs else target_check
  for k in range(start_chunk, cfg.num_chunks):
    state, metrics = chunk_compiled(state, hparams, frozen)
    metrics = jax.device_get(metrics)
    wall = wall_offset + time.perf_counter() - t0
    end_steps = chunk_start_steps(cfg, k + 1)
    _check_finite(metrics, labels, end_steps)
    # This chunk's eval row scores the snapshot taken when its episode started, groups - 1
    # chunks before this one began (the first groups - 1 chunks end no episode: no row).
    has_eval = k + 1 >= groups
    snapshot_steps = chunk_start_steps(cfg, k + 1 - groups)
    new_rows = _rows(labels, metrics, snapshot_steps, wall) if has_eval else []
    rows += new_rows
    if writer is not None and new_rows:
      writer.write(new_rows)
    if not quiet:
      elapsed = max(time.perf_counter() - t_loop, 1e-9)
      rate = (end_steps - chunk_start_steps(cfg, start_chunk)) * batch / elapsed
      eta = (cfg.num_chunks - k - 1) * elapsed / (k + 1 - start_chunk)
      ret = np.asarray(metrics["eval_return"])
      evaluated = (f"eval return (at {_fmt_steps(snapshot_steps)}) {ret.mean():.1f} (min "
                   f"{ret.min():.1f}, max {ret.max():.1f} over {batch}), episode length "
                   f"{_mean_length(metrics)}/{cfg.episode_length}" if has_eval else
                   f"first eval episode ends with chunk {groups}")
      log(f"[{title}] chunk {k + 1}/{cfg.num_chunks}  env steps {_fmt_steps(end_steps)}"
          f"/{_fmt_steps(total)}  {rate / 1e3:.0f}k steps/s  {evaluated}  ETA {eta:.0f}s")
      sys.stdout.flush()
    if ckpt_dir and ckpt_every > 0 and (k + 1) % ckpt_every == 0 and k + 1 < cfg.num_chunks:
      checkpoint.save_state(ckpt_dir, k + 1, state, dict(
          chunks_done=k + 1, wall_s=wall,
          metrics_bytes=writer.size() if writer is not None else 0))
    if on_chunk is not None:
      on_chunk(k, state)
    if k + 1 == cfg.num_chunks:
      break
    mean_return, checked = _mean_return(metrics), None
    if (target_return is not None and has_eval and mean_return >= target_return
        and not cfg.final_eval_envs):
      log(f"[{title}] target return {target_return:g} reached: mean eval return {mean_return:.1f} "
          f"at {_fmt_steps(snapshot_steps)} env steps, known after {wall:.1f}s; stopping at "
          f"{_fmt_steps(end_steps)} env steps")
      break
    if (target_return is not None and margin is not None and has_eval
        and mean_return >= target_return - margin):
      checked = jax.device_get(evaluate(state, hparams, frozen))
      wall = wall_offset + time.perf_counter() - t0
      checked_return = _mean_return(checked)
      if checked_return >= target_return:
        log(f"[{title}] target return {target_return:g} reached: mean eval return "
            f"{checked_return:.1f} at {_fmt_steps(end_steps)} env steps (the params at the chunk's "
            f"end, checked at once), known after {wall:.1f}s; stopping there")
        final = checked
        break
      if not quiet:
        log(f"[{title}] target check after chunk {k + 1}: mean eval return {checked_return:.1f} "
            f"at {_fmt_steps(end_steps)} env steps, below {target_return:g}")
    if time_limit_s is not None and time.perf_counter() - t0 > time_limit_s:
      log(f"[{title}] time limit of {time_limit_s:.0f}s reached after chunk {k + 1}: stopping at "
          f"{_fmt_steps(end_steps)} env steps")
      final = checked   # a check of these params that fell short is their final evaluation
      break
  if final is None:
    final = jax.device_get(evaluate(state, hparams, frozen))
    jax.block_until_ready(state)
    wall = wall_offset + time.perf_counter() - t0
  final_rows = _rows(labels, final, end_steps, wall)
  rows += final_rows
  if writer is not None:
    writer.write(final_rows)
  if not quiet:
    ret = np.asarray(final["eval_return"])
    log(f"[{title}] done in {wall:.1f}s: final eval return {ret.mean():.1f} "
        f"(min {ret.min():.1f}, max {ret.max():.1f} over {batch}), episode length "
        f"{_mean_length(final)}/{cfg.episode_length}")
  return RunResult(state, rows, final, wall, compile_s, programs.memory)


def _mean_return(metrics) -> float:
  """The mean eval return over the runs, in float64 as from the rows' values: a float32 mean
  can round below a target taken from them."""
  return float(np.mean(np.asarray(metrics["eval_return"], np.float64)))


def _fmt_cached(programs: Programs) -> str:
  if not programs.from_trace_cache:
    return ""
  return f" ({', '.join(programs.from_trace_cache)} loaded from the trace cache, not traced)"


def _fmt_groups(groups: int) -> str:
  if groups == 1:
    return ""
  return (f", eval episodes staggered over {groups} chunks ({groups} groups of eval envs; a row "
          f"per chunk from chunk {groups} on)")


def _fmt_final(cfg) -> str:
  if not cfg.final_eval_envs:
    return ""
  return (f", the final evaluation and target checks over {cfg.final_eval_envs} episodes (those "
          f"of `hyperjax evaluate --episodes {cfg.final_eval_envs}`)")


def _mean_length(metrics) -> str:
  """The eval episodes' mean length over the runs, for the progress line: a return that stalls
  while episodes end early (the Ant leaving its healthy height) shows here."""
  return f"{float(np.mean(np.asarray(metrics['eval_length']))):.0f}"


def _buffers(x):
  try:
    return tuple(shard.data.unsafe_buffer_pointer() for shard in x.addressable_shards)
  except Exception:   # not a device array
    return None


def unalias(state, inputs=()):
  """Copies the leaves of ``state`` that share a device buffer with a leaf of ``inputs`` or with
  an earlier leaf (brax's reset returns one array in several places; jit may forward an input
  as an output), so that donating the state donates nothing twice and nothing else. Other
  leaves are kept as they are: copying every leaf would hold two copies of the replay buffers
  at once, doubling the run's peak device memory."""
  seen = {_buffers(x) for x in jax.tree.leaves(inputs)} - {None}
  leaves, treedef = jax.tree.flatten(state)
  out = []
  for x in leaves:
    ptrs = _buffers(x)
    if ptrs is None or ptrs in seen or 0 in ptrs:   # 0: an empty array has no buffer
      x = jnp.copy(x)
    else:
      seen.add(ptrs)
    out.append(x)
  return jax.tree.unflatten(treedef, out)


def _rows(labels, metrics, env_steps, wall):
  rows = []
  for b, label in enumerate(labels):
    row = dict(label, env_steps=int(env_steps), wall_s=round(wall, 3))
    for key in ("eval_return", "eval_return_stderr", "eval_speed", "eval_task_velocity",
                "eval_length", "critic_loss", "actor_loss", "q", "train_reward"):
      if key in metrics:
        row[key] = float(np.asarray(metrics[key])[b])
    rows.append(row)
  return rows


def _check_finite(metrics, labels, env_steps):
  finite = np.asarray(metrics["finite"]).astype(bool)
  if finite.all():
    return
  b = int(np.argmin(finite))
  quantity = "parameters"
  for key in ("critic_loss", "actor_loss", "q"):
    if not math.isfinite(float(np.asarray(metrics[key])[b])):
      quantity = key
      break
  label = labels[b]
  raise NonFiniteError(f"non-finite {quantity} by env step {env_steps} ({label['method']}, "
                       f"direction {label['direction']}, seed {label['seed']})")
