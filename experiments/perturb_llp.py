"""How far can the LLP's weights move before its gait breaks? Random-sign steps, no critic.

Adam's first steps move every parameter by about the learning rate, whatever the gradient's size
(m / sqrt(v) is the gradient's sign at step one); k steps whose signs agree move it by ~k * lr.
This script moves every actor parameter by ``delta`` in a random sign (``params + delta *
sign(N(0, 1))``, one draw per ``--draws``) and plays one deterministic episode of each on the
target direction (draw i of every delta from the same initial state), so a transfer run's
collapse after ``k`` actor updates at ``lr`` can be set against how a step of the same size but
no direction does::

  python experiments/perturb_llp.py --run runs/pre --dir +x --deltas 0,1e-4,1e-3,3e-3,1e-2,3e-2

Prints one row per delta: the mean, min and max return and episode length over the draws, and
the action gap: the RMS over action dims of the moved actor's action minus the LLP's at the same
observation, averaged over an episode's steps (set it against the exploration noise's std, which
the critics' buffer spans around the LLP's actions). The observation statistics stay the LLP's.
One program: all draws of all deltas under one vmap.

``--against RUN`` (a transfer run that fine-tuned this LLP: ``--method finetune`` of the same
seed) takes its trained actor's move ``D = params_ft - params_llp`` instead: rows for ``s * D``
(the run's own direction, scaled by each of ``--scales``) and for ``s * |D| * random sign`` (the
same per-parameter sizes, no direction), so the two differ only in the signs::

  python experiments/perturb_llp.py --run runs/pre --against runs/fine --dir +x --scales 0.5,1
"""

from __future__ import annotations

import argparse
import sys

import jax
import jax.numpy as jnp
import numpy as np


def moved_params(leaves, moves, factor, random, keys) -> list:
  """Row i of every leaf: ``x + factor[i] * m`` where ``random[i]`` is False, else ``x +
  factor[i] * |m| * sign(N(0, 1))`` (one sign per parameter, from that leaf's key)."""
  n = len(factor)
  out = []
  for x, m, k in zip(leaves, moves, keys):
    shape = (n,) + (1,) * jnp.ndim(x)
    rand = jnp.asarray(random).reshape(shape)
    signs = jnp.sign(jax.random.normal(k, (n,) + jnp.shape(x)))
    step = jnp.where(rand, jnp.abs(m) * signs, m)
    out.append(jnp.asarray(x)[None] + jnp.asarray(factor, jnp.float32).reshape(shape) * step)
  return out


def make_rollout(env, policy, llp_params, steps: int):
  """``rollout_fn(params, frozen, obs_stats, task, key) -> (rewards, done, gap)``: ``steps``
  deterministic steps of the moved policy (``render.make_rollout``'s episode), and at each the RMS
  over action dims of its action minus the unmoved LLP's action at the same observation."""
  from hyperjax.envs import episode_env
  base = episode_env(env)

  def rollout_fn(params, frozen, obs_stats, task, key):
    def body(state, _):
      action = policy.apply(params, frozen, state.obs, obs_stats)
      llp_action = policy.apply(llp_params, frozen, state.obs, obs_stats)
      gap = jnp.sqrt(jnp.mean(jnp.square(action - llp_action)))
      state = base.step(state, action)
      return state, (state.reward, state.done, gap)

    _, out = jax.lax.scan(body, base.reset(key, task), None, length=steps)
    return out

  return rollout_fn


def summarise(rewards, done, labels, draws: int, steps: int, gaps=None) -> list[dict]:
  """One dict per label: the returns and lengths of its ``draws`` consecutive episodes, and with
  ``gaps`` each episode's mean action gap over its steps."""
  from hyperjax.render import episode_length
  rows = []
  for j, label in enumerate(labels):
    rets, lens, gap = [], [], []
    for i in range(j * draws, (j + 1) * draws):
      length, _ = episode_length(done[i], steps)
      rets.append(float(np.sum(np.asarray(rewards[i])[:length])))
      lens.append(length)
      if gaps is not None:
        gap.append(float(np.mean(np.asarray(gaps[i])[:length])))
    rows.append(dict(move=label, returns=rets, lengths=lens, **({"gaps": gap} if gap else {})))
  return rows


def main(argv=None) -> int:
  p = argparse.ArgumentParser(prog="perturb_llp.py", description=__doc__.splitlines()[0])
  p.add_argument("--run", default="runs/pre", help="pretrain run directory (its LLP)")
  p.add_argument("--seed-index", type=int, default=0, help="which of the run's LLPs")
  p.add_argument("--dir", default="+x", help="direction of the reward: +x, -x, +y, -y or degrees")
  p.add_argument("--deltas", default="0,1e-4,1e-3,3e-3,1e-2,3e-2",
                 help="comma list of per-parameter step sizes")
  p.add_argument("--draws", type=int, default=4, help="random sign draws per delta")
  p.add_argument("--steps", type=int, default=1000, help="episode length limit")
  p.add_argument("--key", type=int, default=0, help="PRNG seed of the signs and initial states")
  p.add_argument("--against", default=None,
                 help="transfer run whose finetune actor's move from the LLP is scaled")
  p.add_argument("--scales", default="0.25,0.5,1", help="with --against: comma list of scales")
  args = p.parse_args(argv)
  text = args.scales if args.against else args.deltas
  try:
    deltas = [float(d) for d in text.split(",")]
  except ValueError:
    p.error(f"--deltas and --scales must be comma lists of numbers, got {text!r}")
  if args.draws < 1 or any(not np.isfinite(d) or d < 0 for d in deltas):
    p.error("--draws must be positive and every delta (or scale) finite and >= 0")
  if args.steps < 1:
    p.error(f"--steps must be positive, got {args.steps}")

  from hyperjax.envs import task_vector
  from hyperjax.render import load_run_policy
  try:
    rp = load_run_policy(args.run, direction=args.dir, seed_index=args.seed_index)
    if rp.method != "pretrain":
      raise ValueError(f"{args.run} is not a pretrain run")
    ft = args.against and load_run_policy(args.against, method="finetune", direction=args.dir,
                                          seed_index=args.seed_index)
  except ValueError as e:
    p.error(str(e))
  rollout_fn = make_rollout(rp.env, rp.policy, rp.params, args.steps)
  stats = rp.obs_stats if rp.cfg.obs_norm else None
  task = jnp.asarray(task_vector(args.dir))

  leaves, treedef = jax.tree.flatten(rp.params)
  keys = jax.random.split(jax.random.PRNGKey(args.key), len(leaves) + 1)
  if ft:   # rows: s * D (one episode per draw), then s * |D| * random sign
    start = jax.tree.leaves(ft.frozen["actor"])   # the LLP that run fine-tuned
    if jax.tree.structure(ft.params) != treedef or not all(
        np.array_equal(a, b) for a, b in zip(start, leaves)):
      p.error(f"{args.against}'s finetune actor did not start from {args.run}'s LLP (seed index "
              f"{args.seed_index})")
    moves = [jnp.asarray(a) - jnp.asarray(b) for a, b in zip(jax.tree.leaves(ft.params), leaves)]
    sizes = np.concatenate([np.abs(np.asarray(m)).ravel() for m in moves])
    print(f"{args.against}'s finetune actor moved its {sizes.size:,} parameters by |D| mean "
          f"{sizes.mean():.2e}, median {np.median(sizes):.2e}, max {sizes.max():.2e}")
    labels = [f"{s:g} D" for s in deltas] + [f"{s:g} abs(D) random sign" for s in deltas]
    factor = np.tile(np.repeat(deltas, args.draws), 2)
    random = np.repeat([False, True], len(deltas) * args.draws)
  else:
    moves = [jnp.ones_like(jnp.asarray(x)) for x in leaves]
    labels = [f"{d:g}" for d in deltas]
    factor, random = np.repeat(deltas, args.draws), np.ones(len(deltas) * args.draws, bool)
  batch = jax.tree.unflatten(treedef, moved_params(leaves, moves, factor, random, keys[:-1]))
  init_keys = jnp.tile(jax.random.split(keys[-1], args.draws), (len(labels), 1))  # paired
  run = jax.jit(jax.vmap(rollout_fn, in_axes=(0, None, None, None, 0)))
  rewards, done, gaps = jax.device_get(run(batch, rp.frozen, stats, task, init_keys))

  print(f"LLP {args.run} seed index {args.seed_index}, direction {args.dir}, "
        f"{args.draws} draws per delta, episodes of at most {args.steps} steps")
  print("| move | return mean [min, max] | length mean [min, max] | action gap mean [max] |")
  print("|---|---|---|---|")
  for row in summarise(rewards, done, labels, args.draws, args.steps, gaps):
    rets, lens, gap = row["returns"], row["lengths"], row["gaps"]
    print(f"| {row['move']} | {np.mean(rets):,.0f} [{min(rets):,.0f}, {max(rets):,.0f}] | "
          f"{np.mean(lens):.0f} [{min(lens)}, {max(lens)}] | {np.mean(gap):.3f} [{max(gap):.3f}] |")
  return 0


if __name__ == "__main__":
  sys.exit(main())
