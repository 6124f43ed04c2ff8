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

With ``--truth N``, what these critics say is set against the truth: on N env states drawn from
the LLP's own noisy episodes (as its buffer's were; an episode that falls before its draw is
dropped), each of several first actions is taken and the LLP followed after it, deterministically,
for ``--horizon`` steps or to a fall; the discounted return is Q^LLP(s, a) by rollout (the MJX env
is deterministic, so one rollout is exact, up to the horizon's gamma**horizon tail). First actions:
the LLP's; a step along the critics' mean action gradient and one against it, and one in a random
direction (each of RMS ``--truth-step`` per dim, default the exploration std, clipped to the
action box); with ``--moved`` the moved actor's action, and the moved actor followed for 10 steps
and for the whole horizon before the LLP takes over. Each row gives the critics' gain over the
LLP's action (the mean of Q_1, Q_2) and the rollout's, their means and shares above 0, and their
correlation over the states, and the mean of along minus against, halved (the first-order part:
the curvature, which costs both steps alike, cancels). The critics learn the value of the noisy
policy (n-step targets whose first steps are the buffer's noisy actions, a smoothed target
policy), so their level is expected to sit below the deterministic rollout's; ``--truth-noise``
adds noise to the actions after the first (``--truth-draws`` draws per state, the same draws for
each first action of it) to measure that policy's value instead.

  python experiments/critic_gradients.py --llp runs/pre --dir +x --moved runs/fineC -- \\
      --preset cpu --steps 104096 --warmup-actions policy --critic-warmup-steps 96000 \\
      --eval-every 4000 --actor-lr 3e-6

  python experiments/critic_gradients.py --llp runs/pre --dir +x --moved runs/fineC \\
      --truth 512 -- --preset cpu ...   # the same run, and the rollouts' truth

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


def collect_states(env, act, task, noise: float, key, n: int, t_min: int, t_max: int):
  """``(states, fell, t)``: n episodes of ``act(obs)`` plus Gaussian noise of std ``noise``
  (clipped to [-1, 1]), each stopped after its own number of steps t, uniform in [t_min, t_max);
  ``fell``: the episode ended (a terminal step) before its t."""
  key_t, key_ep = jax.random.split(key)
  stops = jax.random.randint(key_t, (n,), t_min, t_max)

  def one(key, stop):
    key_reset, key_noise = jax.random.split(key)
    state = env.reset(key_reset, task)

    def body(carry, t):
      state, fell = carry
      action = act(state.obs)
      action = jnp.clip(action + noise * jax.random.normal(jax.random.fold_in(key_noise, t),
                                                            action.shape), -1.0, 1.0)
      nxt = env.step(state, action)
      go = t < stop
      state = jax.tree.map(lambda a, b: jnp.where(go, a, b), nxt, state)
      return (state, fell | (go & (nxt.done > 0))), None

    (state, fell), _ = jax.lax.scan(body, (state, jnp.zeros((), bool)), jnp.arange(t_max))
    return state, fell

  states, fell = jax.vmap(one)(jax.random.split(key_ep, n), stops)
  return states, fell, stops


def branch_returns(env, llp_act, moved_act, gamma: float, horizon: int, noise: float = 0.0):
  """``returns(state, first, k, key) -> (discounted return, steps before a fall)`` of one env
  state: action ``first``, then ``moved_act`` for steps 1..k-1 and ``llp_act`` after, ``horizon``
  steps or to the first terminal step (its reward counted, none after it). ``noise`` > 0: the
  actions after the first get Gaussian noise of that std (from ``key``; clipped to [-1, 1])."""

  def one(state, first, k, key):
    def body(carry, t):
      state, ret, alive, disc, steps = carry
      action = jnp.where(t < k, moved_act(state.obs), llp_act(state.obs))
      if noise > 0:
        action = jnp.clip(action + noise * jax.random.normal(jax.random.fold_in(key, t),
                                                             action.shape), -1.0, 1.0)
      action = jnp.where(t == 0, first, action)
      nxt = env.step(state, action)
      ret = ret + alive * disc * nxt.reward
      steps = steps + alive
      alive = alive * (1.0 - nxt.done)
      return (nxt, ret, alive, disc * gamma, steps), None

    zero = jnp.zeros((), jnp.float32)
    (_, ret, _, _, steps), _ = jax.lax.scan(body, (state, zero, zero + 1.0, zero + 1.0, zero),
                                            jnp.arange(horizon))
    return ret, steps

  return one


def standard_error(x) -> float:
  """The standard error of the mean of ``x`` (NaN for fewer than two values)."""
  x = np.asarray(x, np.float64)
  return float(x.std(ddof=1) / np.sqrt(x.size)) if x.size > 1 else float("nan")


def gain_row(critic_gain, true_gain) -> str:
  """``critics +m +- se (share > 0), rollouts +m +- se (share > 0), corr c`` over the states
  (se: the standard error of the mean)."""
  c, t = np.asarray(critic_gain, np.float64), np.asarray(true_gain, np.float64)
  corr = np.corrcoef(c, t)[0, 1] if c.size > 1 and c.std() > 0 and t.std() > 0 else float("nan")
  return (f"critics {c.mean():+.2f} +- {standard_error(c):.2f} ({np.mean(c > 0):.2f}), rollouts "
          f"{t.mean():+.2f} +- {standard_error(t):.2f} ({np.mean(t > 0):.2f}), corr {corr:.2f}")


def truth_table(args, cfg, env, policy, frozen, llp_params, ft, learner, q_values):
  """The ``--truth`` rows: the critics' Q gains against the rollouts' (see the module doc)."""
  from hyperjax.envs import episode_env, task_vector
  from hyperjax.normalize import normalize
  base = episode_env(env)
  stats = learner.obs_stats if cfg.obs_norm else None
  llp_act = lambda o: policy.apply(llp_params, frozen, o[None], stats)[0]
  moved_act = llp_act if ft is None else (lambda o: policy.apply(ft.params, frozen, o[None],
                                                                  stats)[0])
  key_s, key_u = jax.random.split(jax.random.PRNGKey(args.key))
  states, fell, stops = jax.jit(lambda k: collect_states(
      base, llp_act, jnp.asarray(task_vector(args.dir)), float(cfg.expl_noise), k, args.truth,
      args.truth_t_min, args.truth_t_max))(key_s)
  keep = np.flatnonzero(~np.asarray(fell))
  if keep.size == 0:
    return [("truth: states kept", "0 (every episode fell before its draw)")]
  states = jax.tree.map(lambda x: x[keep], states)
  n = keep.size
  obs = states.obs
  held = jax.vmap(llp_act)(obs)
  norm_obs = normalize(stats, obs)
  g = action_gradients(q_values, learner.critic, norm_obs, held).mean(axis=0)
  unit = lambda v: v / jnp.maximum(jnp.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
  size = args.truth_step * np.sqrt(held.shape[-1])
  rand = jax.random.normal(key_u, held.shape)
  firsts = {"along": jnp.clip(held + size * unit(g), -1, 1),
            "against": jnp.clip(held - size * unit(g), -1, 1),
            "random": jnp.clip(held + size * unit(rand), -1, 1)}
  ks = {"along": 0, "against": 0, "random": 0}
  if ft is not None:
    moved = jax.vmap(moved_act)(obs)
    for k in (1, 10, args.horizon):
      firsts[f"moved{k}"], ks[f"moved{k}"] = moved, k
  names = ["llp", *firsts]
  first = jnp.concatenate([held] + [firsts[m] for m in names[1:]])
  draws = args.truth_draws if args.truth_noise > 0 else 1
  b = len(names)
  # (draw, first action, state): every first action of a state meets the same noise draws
  k = jnp.asarray(np.tile(np.repeat([0] + [ks[m] for m in names[1:]], n), draws), jnp.int32)
  tiled = jax.tree.map(lambda x: jnp.concatenate([x] * (b * draws)), states)
  noise_keys = jax.random.split(jax.random.fold_in(key_u, 1), draws * n).reshape(draws, 1, n, 2)
  noise_keys = jnp.broadcast_to(noise_keys, (draws, b, n, 2)).reshape(-1, 2)
  one = branch_returns(base, llp_act, moved_act, float(cfg.gamma), args.horizon, args.truth_noise)
  ret, steps = jax.device_get(jax.jit(jax.vmap(one))(tiled, jnp.tile(first, (draws, 1)), k,
                                                      noise_keys))
  ret = ret.reshape(draws, b, n).mean(axis=0)   # the mean over the draws of each state
  steps = steps.reshape(draws, b, n).min(axis=0)  # a fall in any draw counts
  q = {m: np.asarray(q_values(learner.critic, norm_obs, first[i * n:(i + 1) * n]).mean(axis=0))
       for i, m in enumerate(names)}
  if args.truth_out:   # every state's numbers, for other statistics than these rows
    np.savez(args.truth_out, names=np.asarray(names), critics=np.stack([q[m] for m in names]),
             rollouts=ret, steps=steps, k=np.asarray([0] + [ks[m] for m in names[1:]]),
             episode_step=np.asarray(stops)[keep], noise=args.truth_noise, draws=draws)
  step_label = f"RMS {args.truth_step:g} per dim"
  after = (f"the LLP with noise of std {args.truth_noise:g}, {draws} draws" if args.truth_noise
           > 0 else "the LLP, deterministic")
  rows = [("truth: states kept (of drawn), their episode steps, horizon",
           f"{n} (of {args.truth}), [{args.truth_t_min}, {args.truth_t_max}), {args.horizon}"),
          ("truth: after the first action", after),
          ("truth: Q^LLP by rollout at the LLP's action: mean; critics minus it: mean, RMS",
           f"{ret[0].mean():.1f}; {np.mean(q['llp'] - ret[0]):+.1f}, "
           f"{np.sqrt(np.mean(np.square(q['llp'] - ret[0]))):.1f}"),
          ("truth: rollouts of the LLP's action that fall within the horizon",
           f"{np.mean(steps[0] < args.horizon):.2f}")]
  labels = {"along": f"a step along dQ/da ({step_label})",
            "against": f"a step against dQ/da ({step_label})",
            "random": f"a step in a random direction ({step_label})",
            "moved1": "the moved actor's action"}
  i, j = names.index("along"), names.index("against")
  rows.append(("truth: along minus against, half (the gradient's first-order part): critics, "
               "rollouts", gain_row((q["along"] - q["against"]) / 2, (ret[i] - ret[j]) / 2)))
  for i, m in enumerate(names[1:], 1):
    true_gain = ret[i] - ret[0]
    if m in labels:
      rows.append((f"truth: {labels[m]}, then the LLP: gain over the LLP's action",
                   gain_row(q[m] - q["llp"], true_gain)))
    else:
      rows.append((f"truth: the moved actor for {ks[m]} steps, then the LLP: rollouts' gain, "
                   "share > 0, share falling",
                   f"{true_gain.mean():+.2f} +- {standard_error(true_gain):.2f}, "
                   f"{np.mean(true_gain > 0):.2f}, "
                   f"{np.mean(steps[i] < args.horizon):.2f}"))
  return rows


def main(argv=None) -> int:
  argv = list(sys.argv[1:] if argv is None else argv)
  extra = argv[argv.index("--") + 1:] if "--" in argv else []
  argv = argv[:argv.index("--")] if "--" in argv else argv
  p = argparse.ArgumentParser(prog="critic_gradients.py", description=__doc__.splitlines()[0])
  p.add_argument("--llp", required=True, help="pretrain run directory")
  p.add_argument("--dir", default="+x", help="one direction")
  p.add_argument("--moved", default=None, help="a finetune run trained past the release")
  p.add_argument("--states", type=int, default=4096, help="buffer states to measure on")
  p.add_argument("--truth", type=int, default=0,
                 help="env states on which to set the critics against rollouts (0: none)")
  p.add_argument("--horizon", type=int, default=300, help="--truth: rollout steps")
  p.add_argument("--truth-step", type=float, default=None,
                 help="--truth: RMS per action dim of the gradient and random steps "
                      "(default: the run's exploration std)")
  p.add_argument("--truth-t-min", type=int, default=50,
                 help="--truth: the states' episode steps are drawn from [min, max)")
  p.add_argument("--truth-t-max", type=int, default=950, help="--truth: see --truth-t-min")
  p.add_argument("--truth-noise", type=float, default=0.0,
                 help="--truth: std of noise on the actions after the first (0: deterministic)")
  p.add_argument("--truth-draws", type=int, default=4,
                 help="--truth-noise: noise draws per state (the same for every first action)")
  p.add_argument("--truth-out", default=None,
                 help="--truth: write every state's critics' Q, rollout returns and steps (.npz)")
  p.add_argument("--key", type=int, default=0, help="--truth: PRNG seed of the states")
  args = p.parse_args(argv)
  if args.states < 1:
    p.error(f"--states must be positive, got {args.states}")
  if args.truth < 0 or args.horizon < 1:
    p.error(f"--truth must be >= 0 and --horizon positive, got {args.truth} and {args.horizon}")
  if not 0 <= args.truth_t_min < args.truth_t_max:
    p.error(f"--truth-t-min and --truth-t-max must satisfy 0 <= min < max, got "
            f"{args.truth_t_min} and {args.truth_t_max}")
  if not (np.isfinite(args.truth_noise) and args.truth_noise >= 0) or args.truth_draws < 1:
    p.error(f"--truth-noise must be finite and >= 0 and --truth-draws positive, got "
            f"{args.truth_noise} and {args.truth_draws}")
  if args.truth_step is not None and not (np.isfinite(args.truth_step) and args.truth_step > 0):
    p.error(f"--truth-step must be finite and positive, got {args.truth_step}")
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
    captured.update(result=result, cfg=a[0], env=a[1], policy=a[2], frozen=a[5])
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
  stats = learner.obs_stats if captured["cfg"].obs_norm else None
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
  if args.truth:
    if args.truth_step is None:
      args.truth_step = float(captured["cfg"].expl_noise)
    table += truth_table(args, captured["cfg"], captured["env"], policy, frozen, llp_params, ft,
                         learner, q_values)
  print(f"| {args.llp}, {args.dir}: the critics one chunk after the release | value |")
  print("|---|---|")
  for name, value in table:
    print(f"| {name} | {value} |")
  return 0


if __name__ == "__main__":
  sys.exit(main())
