"""What a warm run would save by loading its chunk program exported instead of tracing it.

A warm compile (JAX's persistent compilation cache filled) still traces and lowers every program
before the cache can be asked: 7.6-8.2 s on the forty-first GPU session's H100 and 17.8-21.9 s on
the fifty-first's H200, inside a 120 s goal. This builds the pretraining chunk program of
``--preset`` as ``runner.lower_programs`` does (one seed), and times, in one process:
- tracing and lowering it (``jax.jit(...).lower``), as every run does now;
- ``jax.export`` of the same function on its flattened leaves (the TrainState holds optax and
  flax pytree nodes that ``Exported.serialize`` cannot name), and serializing that;
- deserializing it and lowering ``Exported.call``: what a run would do instead, given the bytes;
- compiling each of the two (``--compile`` only; minutes on a CPU).

  python experiments/export_probe.py --preset fast

Needs the ``flatbuffers`` package (``Exported.serialize`` imports it; not a hyperjax dependency).
Prints one JSON line of seconds and the serialized size in bytes."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import jax.numpy as jnp


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
  p.add_argument("--preset", default="fast")
  p.add_argument("--compile", action="store_true", help="also compile both programs, timed")
  args = p.parse_args(argv)
  try:
    import flatbuffers  # noqa: F401  (Exported.serialize needs it)
  except ImportError:
    raise SystemExit("export_probe.py: needs the flatbuffers package (pip install flatbuffers)")
  from jax import export
  from hyperjax.commands import build_env
  from hyperjax.config import make_config
  from hyperjax.ddpg import make_actor_policy
  from hyperjax.runner import stack_hparams
  from hyperjax.train import make_train
  try:
    cfg = make_config(args.preset)
  except ValueError as e:
    raise SystemExit(f"export_probe.py: {e}") from None
  env = build_env(cfg)
  policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                             cfg.layer_norm)
  keys = jnp.stack([jax.random.PRNGKey(0)])
  hparams = stack_hparams([cfg.hparams()])
  trainer = make_train(cfg, env, policy)

  def one_chunk(state, hp, frozen):   # as runner.lower_programs builds it
    state, metrics = jax.lax.scan(lambda s, _: trainer.chunk(s, hp, frozen), state, None, length=1)
    return state, jax.tree.map(lambda x: x[0], metrics)

  times = {}

  def timed(name, fn):
    t = time.perf_counter()
    out = fn()
    times[name] = round(time.perf_counter() - t, 2)
    return out

  state = timed("eval_shape_init_s", lambda: jax.eval_shape(
      jax.jit(jax.vmap(trainer.init)), keys, hparams, {}))
  chunk = jax.jit(jax.vmap(one_chunk), donate_argnums=0)
  lowered = timed("lower_s", lambda: chunk.lower(state, hparams, {}))

  leaves, treedef = jax.tree.flatten((state, hparams, {}))
  batched = jax.vmap(one_chunk)

  def flat(*xs):
    return jax.tree.leaves(batched(*jax.tree.unflatten(treedef, xs)))

  donate = tuple(range(len(jax.tree.leaves(state))))
  exported = timed("export_s", lambda: export.export(jax.jit(flat, donate_argnums=donate))(*leaves))
  blob = timed("serialize_s", exported.serialize)
  loaded = timed("deserialize_s", lambda: export.deserialize(blob))
  lowered2 = timed("lower_exported_s", lambda: jax.jit(loaded.call).lower(*leaves))
  if args.compile:
    timed("compile_s", lowered.compile)
    timed("compile_exported_s", lowered2.compile)
  print(json.dumps(dict(device=jax.devices()[0].device_kind, preset=args.preset,
                        serialized_bytes=len(blob), **times)))


if __name__ == "__main__":
  main()
