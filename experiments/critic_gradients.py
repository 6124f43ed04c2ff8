"""Where do the critics point the held LLP at the release? Their action gradients, measured.

Runs ``hyperjax transfer --method finetune`` with a critic warm-up, to one chunk past the
release (the program refuses a run that holds the actor to its end: pass ``--steps`` = warm-up +
hold + one chunk), keeps the final training state in memory, and on ``--states`` states drawn
from its replay buffer measures, at the LLP's own action (the actor's start):

- the cosine between the two critics' action gradients ``dQ_1/da`` and ``dQ_2/da`` at the LLP's
  action (about 1 if they agree; about 0 if each points its own way, as fitting noise would);
- with ``--moved RUN`` (a finetune run of the same LLP, seed and hold, trained past the release):
  the cosine between the mean critic's gradient and that run's action change ``pi_ft(s) -
  pi_LLP(s)``, and the critics' ``Q(s, pi_ft(s)) - Q(s, pi_LLP(s))`` (what they make of it);
- the size of the gradient (``|dQ/da|`` times the exploration std: the value of an action change
  of that size, to first order) against the critics' TD error (the loss per critic, square-rooted).

  python experiments/critic_gradients.py --llp runs/pre --dir +x --moved runs/fineC -- \\
      --preset cpu --steps 104096 --warmup-actions policy --critic-warmup-steps 96000 \\
      --eval-every 4000 --actor-lr 3e-6

Everything after ``--`` goes to ``hyperjax transfer`` (its ``--out`` defaults to a temporary
directory, removed afterwards). Prints one table.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile

import jax
import jax.numpy as jnp
import numpy as np


def cosine(a, b):
  """Row-wise cosine of two ``(n, d)`` arrays (0 where either row is 0)."""
  num = jnp.sum(a * b, axis=-1)
  den = jnp.linalg.norm(a, axis=-1) * jnp.linalg.norm(b, axis=-1)
  return jnp.where(den > 0, num / jnp.where(den > 0, den, 1.0), 0.0)


def action_gradients(q_values, critic, obs, action):
  """``dQ_j/da`` of every critic j at ``(obs, action)``: shape ``(num_critics, n, action)``;
  ``q_values`` is ``ddpg.make_q_values(cfg)`` (a distributional critic's mean included)."""
  grad = jax.vmap(jax.grad(lambda a, o, j: q_values(critic, o[None], a[None])[j, 0]),
                  in_axes=(0, 0, None))
  num = jax.tree.leaves(critic)[0].shape[0]
  return jnp.stack([grad(action, obs, j) for j in range(num)])


def main(argv=None) -> int:
  argv = list(sys.argv[1:] if argv is None else argv)
  extra = argv[argv.index("--") + 1:] if "--" in argv else []
  argv = argv[:argv.index("--")] if "--" in argv else argv
  p = argparse.ArgumentParser(prog="critic_gradients.py", description=__doc__.splitlines()[0])
  p.add_argument("--llp", required=True, help="pretrain run directory")
  p.add_argument("--dir", default="+x", help="one direction")
  p.add_argument("--moved", default=None, help="a finetune run trained past the release")
  p.add_argument("--states", type=int, default=4096, help="buffer states to measure on")
  args = p.parse_args(argv)
  if args.states < 1:
    p.error(f"--states must be positive, got {args.states}")
  if "--method" in extra or "--dir" in extra or "--seeds" in extra:
    p.error("--method, --dir and --seeds are this script's (finetune, --dir, one seed)")

  from hyperjax import cli, ddpg, runner
  from hyperjax.normalize import normalize
  from hyperjax.render import load_run_policy
  ft = None
  if args.moved:   # before the run, so a bad path costs nothing
    try:
      ft = load_run_policy(args.moved, method="finetune", direction=args.dir)
    except ValueError as e:
      p.error(str(e))
  captured = {}
  run_training = runner.run_training

  def keep(*a, **k):   # commands.transfer imports run_training when it runs: this one
    result = run_training(*a, **k)
    captured.update(result=result, cfg=a[0], policy=a[2], frozen=a[5])
    return result

  runner.run_training = keep
  scratch = None
  if "--out" not in extra:   # the run directory is not kept unless asked for
    scratch = tempfile.mkdtemp(prefix="critic-gradients-")
    extra += ["--out", os.path.join(scratch, "run")]
  try:
    code = cli.main(["transfer", "--method", "finetune", "--llp", args.llp, "--dir", args.dir,
                     "--seeds", "1", "--quiet", "--ckpt-every", "0", *extra])
  finally:
    runner.run_training = run_training
    if scratch:
      shutil.rmtree(scratch, ignore_errors=True)
  if code != 0 or "result" not in captured:
    return code or 1
  state = captured["result"].state
  pick = lambda tree: jax.tree.map(lambda x: x[0], tree)   # the one (direction, seed)
  learner, buffer, frozen = pick(state.learner), pick(state.buffer), pick(captured["frozen"])
  policy = captured["policy"]
  rows = int(buffer.count)
  obs_all = np.asarray(buffer.data["obs"][:rows]).reshape(-1, buffer.data["obs"].shape[-1])
  idx = np.random.default_rng(0).choice(len(obs_all), min(args.states, len(obs_all)), False)
  obs = jnp.asarray(obs_all[idx])
  stats = learner.obs_stats
  llp_params = policy.init(jax.random.PRNGKey(0), frozen)   # finetune: the LLP's own params
  held = policy.apply(llp_params, frozen, obs, stats)
  norm_obs = normalize(stats, obs)
  q_values = ddpg.make_q_values(captured["cfg"])
  grads = action_gradients(q_values, learner.critic, norm_obs, held)   # (2, n, a)
  q_held = q_values(learner.critic, norm_obs, held)                     # (2, n)
  g_mean = grads.mean(axis=0)
  size = jnp.linalg.norm(g_mean, axis=-1)
  noise = float(captured["cfg"].expl_noise)
  loss = float([r for r in captured["result"].rows if r.get("critic_loss") is not None][-1]
               ["critic_loss"])
  two = cosine(grads[0], grads[1])
  table = [("states (from the buffer's rows)", f"{len(idx):,}"),
           ("cos(dQ1/da, dQ2/da): mean, median, 10th pct",
            f"{float(two.mean()):.3f}, {float(jnp.median(two)):.3f}, "
            f"{float(jnp.percentile(two, 10)):.3f}"),
           ("|dQ/da| (mean critic): median", f"{float(jnp.median(size)):.2f}"),
           (f"first-order Q gain of a step along dQ/da of RMS {noise:g} per dim: median",
            f"{float(jnp.median(size)) * noise * np.sqrt(held.shape[-1]):.2f}"),
           ("TD error per critic, RMS (the last chunk's critic loss / 2, square-rooted)",
            f"{np.sqrt(loss / 2):.2f}"),
           ("Q at the LLP's action: mean", f"{float(q_held.mean()):.1f}")]
  if ft is not None:
    moved = policy.apply(ft.params, frozen, obs, stats)
    change = moved - held
    along = cosine(g_mean, change)
    q_moved = q_values(learner.critic, norm_obs, moved)
    gain = (q_moved - q_held).mean(axis=0)
    table += [("action change of --moved: RMS per dim",
               f"{float(jnp.sqrt(jnp.mean(jnp.square(change)))):.3f}"),
              ("cos(dQ/da, action change): mean, median, share > 0",
               f"{float(along.mean()):.3f}, {float(jnp.median(along)):.3f}, "
               f"{float(jnp.mean(along > 0)):.2f}"),
              ("Q(moved) - Q(LLP) by these critics: mean, share > 0",
               f"{float(gain.mean()):+.2f}, {float(jnp.mean(gain > 0)):.2f}")]
  print(f"| {args.llp}, {args.dir}: the critics one chunk after the release | value |")
  print("|---|---|")
  for name, value in table:
    print(f"| {name} | {value} |")
  return 0


if __name__ == "__main__":
  sys.exit(main())
