"""Where an iteration's gradient updates spend their time: the learner alone, no env.

Times ``train.make_learn`` (the ``updates_per_step`` updates of one iteration) on a full replay
buffer of random transitions, as one jitted ``lax.scan`` of ``--iters`` iterations, for a list
of variants of the ``fast`` preset (actor-update schedule, unroll, critic precision, batch,
updates per step, critic width). Prints ms per iteration and per update and writes JSON.

  python experiments/profile_update.py --out runs/profile            # the default variants
  python experiments/profile_update.py --tiny                        # CPU smoke version (tests)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import jax.numpy as jnp
import numpy as np

# name -> (config overrides, static_delay[, jax.default_matmul_precision for the whole program])
VARIANTS = {
    "fast (cond schedule, as of 2026-12-13)": ({}, False),
    "fast (static schedule)": ({}, True),
    "static, unroll 4": (dict(update_unroll=4), True),
    "static, bf16 critics": (dict(critic_dtype="bfloat16"), True),
    "static, bf16, unroll 4": (dict(critic_dtype="bfloat16", update_unroll=4), True),
    "static, 2 updates x batch 32768": (dict(updates_per_step=2, batch_size=32768), True),
    "static, bf16, 2 x 32768": (dict(updates_per_step=2, batch_size=32768,
                                     critic_dtype="bfloat16"), True),
    "static, all matmuls tf32": ({}, True, "tensorfloat32"),
    "static, all matmuls full f32": ({}, True, "float32"),
    "static, critics 256x256": (dict(critic_hidden=(256, 256)), True),
    "static, 4 updates x batch 8192": (dict(updates_per_step=4, batch_size=8192), True),
    "static, per-update sampling (before 2026-12-14)": (dict(presample=False), True),
    # The `fast` preset's optimizer since the tenth GPU session: the same as its static schedule.
    "static, flat optimizer": (dict(flat_optimizer=True), True),
    "static, per-array optimizer (before the tenth GPU session)": (dict(flat_optimizer=False),
                                                                    True),
}


def time_learn(cfg, obs_size, action_size, static_delay, iters, repeats=3, precision=None):
  from hyperjax import networks
  from hyperjax.buffer import make_buffer
  from hyperjax.ddpg import make_actor_policy, make_update
  from hyperjax.train import make_learn
  policy = make_actor_policy(obs_size, action_size, cfg.actor_hidden, cfg.layer_norm)
  buffer = make_buffer(cfg.buffer_size, cfg.num_envs, obs_size, action_size, cfg.batch_size,
                       cfg.n_step)
  init_learner, update = make_update(cfg, policy)
  learn = make_learn(cfg, policy, buffer, update, static_delay)   # cfg.presample
  hp = cfg.hparams()
  key = jax.random.PRNGKey(0)
  critic = networks.critic_init(key, obs_size, action_size, cfg.critic_hidden, cfg.layer_norm,
                                num_atoms=cfg.critic_atoms)
  learner = init_learner(key, {}, critic)
  state = buffer.init()
  data = {k: jax.random.normal(jax.random.fold_in(key, i), v.shape) * (0.1 if k in
                                                                        ("terminated", "done") else 1)
          for i, (k, v) in enumerate(state.data.items())}
  data["terminated"] = (data["terminated"] > 0.3).astype(jnp.float32)
  data["done"] = jnp.maximum(data["terminated"], (data["done"] > 0.3).astype(jnp.float32))
  state = state.replace(data=data, count=jnp.int32(buffer.rows), pos=jnp.int32(0))

  @jax.jit
  def run(learner, buffer_state, key):   # the buffer is an argument, as in the trainer's carry
    def body(learner, k):
      learner, m = learn(learner, buffer_state, {}, hp, k)
      return learner, m["critic_loss"].mean()
    return jax.lax.scan(body, learner, jax.random.split(key, iters))

  t = time.perf_counter()
  with jax.default_matmul_precision(precision):
    compiled = run.lower(learner, state, key).compile()
  compile_s = time.perf_counter() - t
  learner, _ = jax.block_until_ready(compiled(learner, state, key))
  times = []
  for i in range(repeats):
    t = time.perf_counter()
    learner, losses = jax.block_until_ready(compiled(learner, state,
                                                     jax.random.fold_in(key, i + 1)))
    times.append(time.perf_counter() - t)
  s = float(np.median(times))
  return dict(ms_per_iter=1e3 * s / iters, ms_per_update=1e3 * s / iters / cfg.updates_per_step,
              samples_per_us=cfg.batch_size * cfg.updates_per_step * iters / s / 1e6,
              compile_s=compile_s, finite=bool(np.isfinite(np.asarray(losses)).all()))


# Variants that change speed only, not what is learned per update (same batch, updates, widths).
SAME_LEARNING = ("fast (static schedule)", "static, unroll 4", "static, bf16 critics",
                 "static, bf16, unroll 4", "static, flat optimizer",
                 "static, per-array optimizer (before the tenth GPU session)")


def pick_flags(path: str, margin: float = 0.9) -> str:
  """CLI flags of the fastest SAME_LEARNING variant in a profile_update.json, if it beats the
  plain static schedule by more than ``1 - margin``; else none."""
  rows = {r["variant"]: r for r in json.load(open(path))["rows"]}
  base = rows.get(SAME_LEARNING[0])
  best = min((rows[n] for n in SAME_LEARNING if n in rows), key=lambda r: r["ms_per_iter"],
             default=None)
  if base is None or best is None or best["ms_per_iter"] > margin * base["ms_per_iter"]:
    return ""
  flags = []
  if best["critic_dtype"] != "float32":
    flags.append(f"--critic-dtype {best['critic_dtype']}")
  if "unroll" in best["variant"]:
    flags.append("--update-unroll 4")
  if "flat optimizer" in best["variant"]:
    flags.append("--flat-optimizer true")
  if "per-array optimizer" in best["variant"]:
    flags.append("--flat-optimizer false")
  return " ".join(flags)


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--out", default=os.path.join("runs", "profile"))
  p.add_argument("--preset", default="fast")
  p.add_argument("--iters", type=int, default=200)
  p.add_argument("--obs-size", type=int, default=27)
  p.add_argument("--action-size", type=int, default=8)
  p.add_argument("--tiny", action="store_true", help="CPU smoke version: small preset, 2 variants")
  p.add_argument("--variants", default=None, metavar="SUBSTR,...",
                 help="only the variants whose names contain one of these substrings")
  p.add_argument("--pick", default=None, metavar="JSON",
                 help="print the CLI flags of the fastest same-learning variant in JSON and exit")
  args = p.parse_args(argv)
  if args.pick:   # before importing hyperjax: its import chatter must not reach stdout
    try:
      flags = pick_flags(args.pick)
    except (OSError, ValueError, KeyError) as e:   # no or partial profile: no flags
      print(f"profile_update --pick: {args.pick}: {e}; no flags", file=sys.stderr)
      flags = ""
    print(flags)
    return 0
  from hyperjax.config import make_config
  os.makedirs(args.out, exist_ok=True)
  preset, iters = ("smoke", 3) if args.tiny else (args.preset, args.iters)
  names = list(VARIANTS)[:2] if args.tiny else list(VARIANTS)
  if args.variants:
    wanted = [w for w in args.variants.split(",") if w]
    names = [n for n in VARIANTS if any(w in n for w in wanted)]
    if not names:
      raise SystemExit(f"profile_update.py: no variant matches --variants {args.variants!r}; "
                       f"variants: {', '.join(VARIANTS)}")
  device = jax.devices()[0].device_kind
  print(f"profile_update on {device} (jax {jax.__version__}), preset {preset}, {iters} iterations")
  rows = []
  for name in names:
    overrides, static, *rest = VARIANTS[name]
    precision = rest[0] if rest else None
    if args.tiny:
      overrides = {k: v for k, v in overrides.items() if k not in ("batch_size",)}
    cfg = make_config(preset, env="ant", **overrides)
    r = time_learn(cfg, args.obs_size, args.action_size, static, iters, precision=precision)
    r.update(variant=name, batch_size=cfg.batch_size, updates_per_step=cfg.updates_per_step,
             critic_hidden=list(cfg.critic_hidden), critic_dtype=cfg.critic_dtype)
    rows.append(r)
    print(f"  {name:40s} {r['ms_per_iter']:8.3f} ms/iter {r['ms_per_update']:7.3f} ms/update "
          f"{r['samples_per_us']:7.2f} samples/us  compile {r['compile_s']:.1f}s", flush=True)
    # Rewritten after every variant (atomically), so a run cut off by a time limit keeps the rows
    # it measured: on a GPU each variant compiles for 15-45 s.
    path = os.path.join(args.out, "profile_update.json")
    with open(path + ".tmp", "w") as f:
      json.dump(dict(device=device, jax=jax.__version__, preset=preset, iters=iters, rows=rows),
                f, indent=2)
    os.replace(path + ".tmp", path)
  print("| variant | ms / iteration | ms / update | sampled transitions / us | compile (s) |")
  print("|---|---:|---:|---:|---:|")
  for r in rows:
    print(f"| {r['variant']} | {r['ms_per_iter']:.2f} | {r['ms_per_update']:.3f} | "
          f"{r['samples_per_us']:.2f} | {r['compile_s']:.1f} |")
  return 0


if __name__ == "__main__":
  sys.exit(main())
