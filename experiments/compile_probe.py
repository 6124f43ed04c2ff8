"""How long a pretraining run's programs take to compile, and what that costs per chunk.

Builds the programs of `hyperjax pretrain` (init, warm-up, chunk, evaluate) exactly as the CLI
does, compiles them with ``runner.prepare`` (timed), then runs init, the warm-up and ``--chunks``
chunks (timed after the first, which still includes its first-call costs). Run it once per
``XLA_FLAGS`` setting, each in a fresh process (XLA reads the flags at start-up):

  XLA_FLAGS=--xla_gpu_autotune_level=0 python experiments/compile_probe.py --preset fast
  python experiments/compile_probe.py --preset smoke --env point          # CPU smoke version

Config fields are set with the flags of `hyperjax pretrain` (``--batch-size 2048`` ...).

``--seeds N`` vmaps N seeds in the one program (seed scaling: compare chunk_median_s with 1).
``--trace DIR`` then profiles one more chunk (``trace_summary.py``: device time per named scope).

Prints one JSON line: compile_s, chunk_s (median of the timed chunks), env_steps_per_s (summed
over the seeds).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import numpy as np


MAX_TRACE_ITERS = 200   # ~3,000 kernels an iteration on a GPU: 200 make a ~600k-event trace


def main(argv=None):
  from hyperjax import cli
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
  p.add_argument("--preset", default="fast")
  p.add_argument("--chunks", type=int, default=2, help="chunks to run after compiling (>= 1)")
  p.add_argument("--seeds", type=int, default=1, help="seeds under vmap in the one program (>= 1)")
  p.add_argument("--trace", default=None, metavar="DIR",
                 help="then profile one more chunk into DIR (jax.profiler, with the chunk's HLO "
                      "text) and print trace_summary.py's table of it")
  p.add_argument("--compile-cache", default=None, metavar="DIR",
                 help="JAX's persistent compilation cache in DIR, as `hyperjax pretrain "
                      "--compile-cache` (a second probe with the same DIR times a warm compile)")
  p.add_argument("--lower-only", action="store_true",
                 help="only trace and lower the four programs (no compile, no chunk): print the "
                      "seconds each took, in the order the CLI lowers them")
  cli._add_config_options(p)   # every config field as `hyperjax pretrain` takes it
  args = p.parse_args(argv)
  try:
    cli._use_compile_cache(args.compile_cache)   # before anything compiles
  except cli.UsageError as e:
    raise SystemExit(f"compile_probe.py: {e}") from None
  if args.chunks < 1:
    raise SystemExit("compile_probe.py: --chunks must be >= 1")
  if args.seeds < 1:
    raise SystemExit("compile_probe.py: --seeds must be >= 1")
  from hyperjax.commands import build_env
  from hyperjax.config import make_config
  from hyperjax.ddpg import make_actor_policy
  from hyperjax.runner import prepare, program_memory, stack_hparams, unalias
  overrides = cli._config_overrides(args)
  t_start = time.perf_counter()
  try:
    cfg = make_config(args.preset, **overrides)
  except ValueError as e:
    raise SystemExit(f"compile_probe.py: {e}") from None
  if args.trace and cfg.iters_per_chunk > MAX_TRACE_ITERS:
    raise SystemExit(
        f"compile_probe.py: --trace profiles one chunk, and this one has {cfg.iters_per_chunk} "
        f"iterations (at most {MAX_TRACE_ITERS}: a trace holds every kernel of every iteration); "
        f"shorten it, e.g. --episode-length 100 --eval-every {100 * cfg.num_envs}")
  env = build_env(cfg)
  policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                             cfg.layer_norm)
  keys = jax.numpy.stack([jax.random.PRNGKey(s) for s in range(args.seeds)])
  hparams = stack_hparams([cfg.hparams()] * args.seeds)
  if args.lower_only:
    from hyperjax.runner import lower_programs
    marks, names = [time.perf_counter()], []
    lower_programs(cfg, env, policy, keys, hparams, {},
                   on_lowered=lambda _, name, __: (names.append(name),
                                                   marks.append(time.perf_counter())))
    print(json.dumps(dict(
        device=jax.devices()[0].device_kind, preset=args.preset, seeds=args.seeds,
        overrides={k: str(v) for k, v in overrides.items()},
        setup_s=round(marks[0] - t_start, 2), lower_s=round(marks[-1] - marks[0], 2),
        lower_program_s={n: round(b - a, 2) for n, a, b in zip(names, marks, marks[1:])})))
    return
  t0 = time.perf_counter()
  programs = prepare(cfg, env, policy, keys, hparams, {})
  compile_s = time.perf_counter() - t0
  c = programs.compiled
  state = unalias(c["init"](programs.keys, programs.hparams, {}), (programs.keys, programs.hparams))
  state = jax.block_until_ready(c["warmup"](state, programs.hparams, {}))
  times = []
  for _ in range(args.chunks):
    t = time.perf_counter()
    state, metrics = c["chunk"](state, programs.hparams, {})
    jax.block_until_ready(metrics)
    times.append(time.perf_counter() - t)
  timed = times[1:] or times
  if args.trace:
    os.makedirs(args.trace, exist_ok=True)
    hlo = c["chunk"].as_text()
    with open(os.path.join(args.trace, "chunk.hlo.txt"), "w") as f:
      f.write(hlo)
    with jax.profiler.trace(args.trace, create_perfetto_trace=True):
      state, metrics = c["chunk"](state, programs.hparams, {})
      jax.block_until_ready(metrics)
    import trace_summary
    summary = trace_summary.summarize(trace_summary.find_trace(args.trace), hlo,
                                      cfg.iters_per_chunk)
    with open(os.path.join(args.trace, "summary.json"), "w") as f:
      json.dump(summary, f, indent=2)
    print(trace_summary.table(summary), file=sys.stderr)
  chunk_s = float(np.median(timed))
  memory = program_memory(c["chunk"])
  print(json.dumps(dict(
      xla_flags=os.environ.get("XLA_FLAGS", ""), device=jax.devices()[0].device_kind,
      preset=args.preset, seeds=args.seeds, overrides={k: str(v) for k, v in overrides.items()},
      compile_cache=args.compile_cache,
      setup_s=round(t0 - t_start, 2), compile_s=round(compile_s, 2),
      chunk_s=[round(t, 3) for t in times], chunk_median_s=round(chunk_s, 3),
      env_steps_per_s=round(cfg.iters_per_chunk * cfg.num_envs * args.seeds / chunk_s),
      # The chunk program's device memory (XLA's buffer assignment): its temporaries show a
      # copy of the replay buffer if XLA makes one.
      chunk_temp_gb=round(memory.get("temp_bytes", float("nan")) / 2**30, 6),
      chunk_peak_gb=round(memory.get("peak_bytes", float("nan")) / 2**30, 6),
      eval_return=float(np.asarray(metrics["eval_return"]).mean()))))


if __name__ == "__main__":
  main()
