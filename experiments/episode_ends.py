"""How a run's deterministic evaluation episodes end: length, return and, on the Ant, why.

A mean eval return that stalls while speed rises can hide a bimodal set of episodes: some run
the whole time limit, some end early because the torso left its healthy height range (fell
below it or bounced above it). This rolls out ``--episodes`` deterministic episodes of one
seed's policy (the same rollout as ``hyperjax render``: the unwrapped env, no exploration noise)
and prints one row per episode, sorted by length, and a summary.

  python experiments/episode_ends.py runs/pre --episodes 32 --seed-index 0
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import jax.numpy as jnp
import numpy as np


def cause(z_end: float, ended: bool, z_range) -> str | None:
  """Why an Ant episode ended: 'below' or 'above' the healthy torso heights, or None if it ran to
  its time limit (or ended inside the range, which this env does not do)."""
  if not ended:
    return None
  low, high = z_range
  return "below" if z_end < low else "above" if z_end > high else None


def episode_ends(run_dir: str, episodes: int, seed_index: int = 0, key: int = 7) -> list[dict]:
  """One dict per episode: length, return, ended (terminated before the time limit), and on the
  Ant the torso height at the end and the cause ('below', 'above' the healthy range, or None)."""
  from hyperjax import render
  from hyperjax.envs import task_vector
  if episodes <= 0:
    raise ValueError(f"--episodes must be positive, got {episodes}")
  rp = render.load_run_policy(run_dir, seed_index=seed_index)
  steps = rp.cfg.episode_length
  rollout_fn = jax.vmap(render.make_rollout(rp.env, rp.policy, steps),
                        in_axes=(None, None, None, None, 0))
  stats = rp.obs_stats if rp.cfg.obs_norm else None
  task = jnp.asarray(task_vector(None if rp.direction == "any" else rp.direction))
  qpos, rewards, done = jax.device_get(jax.jit(rollout_fn)(
      rp.params, rp.frozen, stats, task, jax.random.split(jax.random.PRNGKey(key), episodes)))
  z_range = getattr(getattr(rp.env, "unwrapped", rp.env), "_healthy_z_range", None)
  rows = []
  for i in range(episodes):
    length, ended = render.episode_length(done[i], steps)
    row = dict(episode=i, length=length, ret=float(np.sum(rewards[i, :length])), ended=ended)
    if z_range is not None:   # MJX Ant: qpos[2] is the torso height
      z = float(qpos[i, length, 2])
      row["z_end"] = z
      row["cause"] = cause(z, ended, z_range)
    rows.append(row)
  return rows


def summary(rows: list[dict]) -> dict:
  full = [r for r in rows if not r["ended"]]
  out = dict(episodes=len(rows), mean_return=float(np.mean([r["ret"] for r in rows])),
             mean_length=float(np.mean([r["length"] for r in rows])), full_length=len(full),
             mean_return_full=float(np.mean([r["ret"] for r in full])) if full else None)
  if rows and "cause" in rows[0]:
    out["below"] = sum(r["cause"] == "below" for r in rows)
    out["above"] = sum(r["cause"] == "above" for r in rows)
  return out


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("run_dir")
  p.add_argument("--episodes", type=int, default=32)
  p.add_argument("--seed-index", type=int, default=0)
  p.add_argument("--key", type=int, default=7, help="PRNG seed of the initial states")
  p.add_argument("--json", default=None, help="also write the rows and summary here")
  args = p.parse_args(argv)
  try:
    rows = episode_ends(args.run_dir, args.episodes, args.seed_index, args.key)
  except ValueError as e:
    raise SystemExit(f"episode_ends.py: {e}") from None
  ant = "cause" in rows[0]
  print("| length | return | ended early |" + (" torso z at end | cause |" if ant else ""))
  print("|---:|---:|---|" + ("---:|---|" if ant else ""))
  for r in sorted(rows, key=lambda r: (r["length"], r["ret"])):
    line = f"| {r['length']} | {r['ret']:.0f} | {'yes' if r['ended'] else 'no'} |"
    if ant:
      line += f" {r['z_end']:.3f} | {r['cause'] or '-'} |"
    print(line)
  s = summary(rows)
  print(json.dumps(s))
  if args.json:
    with open(args.json, "w") as f:
      json.dump(dict(rows=rows, summary=s), f, indent=1)


if __name__ == "__main__":
  main()
