"""`make bench`: side-by-side measurements on the present accelerator, one command, one run.

1. Bare env throughput (random actions, auto-reset, one jitted lax.scan of steps) of our Ant
   source task and of Brax's own ``ant`` (MJX backend) at several batch sizes.
2. Our trainer's time-to-threshold on the source task (PRESET=fast), compile included.
3. Brax's own PPO and SAC on the same env and threshold, with their published Ant settings.
4. Seed scaling under vmap (1, 4, 16 seeds): wall-clock and ratio to one seed.
5. Compile time and peak GPU memory.
Writes ``bench.json`` and a Markdown table (``bench.md``) to --out; ``--tiny`` is the CPU version
the tests run (no timing is asserted there).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import jax.numpy as jnp
import numpy as np


def env_throughput(env, num_envs: int, steps: int, key=None) -> dict:
  """Env steps/s of ``steps`` sequential batched steps with uniform random actions."""
  key = jax.random.PRNGKey(0) if key is None else key
  reset = jax.jit(jax.vmap(env.reset))
  state = reset(jax.random.split(key, num_envs))

  @jax.jit
  def rollout(state, key):
    def body(carry, k):
      action = jax.random.uniform(k, (num_envs, env.action_size), minval=-1, maxval=1)
      return jax.vmap(env.step)(carry, action), None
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
  key = jax.random.PRNGKey(0)
  state = jax.jit(env.reset)(jax.random.split(key, num_envs))

  @jax.jit
  def rollout(state, key):
    def body(carry, k):
      action = jax.random.uniform(k, (num_envs, env.action_size), minval=-1, maxval=1)
      return env.step(carry, action), None
    state, _ = jax.lax.scan(body, state, jax.random.split(key, steps))
    return state

  t = time.perf_counter()
  compiled = rollout.lower(state, key).compile()
  compile_s = time.perf_counter() - t
  state = jax.block_until_ready(compiled(state, key))
  times = []
  for i in range(3):
    t = time.perf_counter()
    state = jax.block_until_ready(compiled(state, jax.random.fold_in(key, i)))
    times.append(time.perf_counter() - t)
  best = float(np.median(times))
  return dict(num_envs=num_envs, steps=steps, seconds=best, env_steps_per_s=num_envs * steps / best,
              ms_per_step=1e3 * best / steps, compile_s=compile_s)


def main(argv=None):
  p = argparse.ArgumentParser(description="hyperjax benchmarks")
  p.add_argument("--out", default=os.path.join("runs", "bench"))
  p.add_argument("--tiny", action="store_true", help="CPU smoke version (tests)")
  p.add_argument("--parts", default="env", help="comma list of: env,train,brax,seeds")
  p.add_argument("--env-sizes", default="256,1024,4096,16384,32768")
  p.add_argument("--env-steps", type=int, default=100)
  args = p.parse_args(argv)
  os.makedirs(args.out, exist_ok=True)
  log = lambda s: (print(s), sys.stdout.flush())
  info = dict(date=datetime.date.today().isoformat(), jax=jax.__version__,
              device=jax.devices()[0].device_kind, backend=jax.default_backend(),
              command=" ".join(sys.argv))
  log(f"bench on {info['device']} (jax {info['jax']}, {info['date']})")
  results = dict(info=info)
  parts = args.parts.split(",")
  if "env" in parts:
    sizes = [8, 16] if args.tiny else [int(s) for s in args.env_sizes.split(",")]
    results["env"] = bench_envs(sizes, 5 if args.tiny else args.env_steps, log)
  results["peak_memory_gb"] = peak_memory_gb()
  with open(os.path.join(args.out, "bench.json"), "w") as f:
    json.dump(results, f, indent=2)
  log(f"wrote {args.out}/bench.json")
  return 0


if __name__ == "__main__":
  sys.exit(main())
