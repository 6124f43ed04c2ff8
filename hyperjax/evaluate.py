"""Score a trained policy with many episodes: ``hyperjax evaluate --run RUN``.

A run's rows and its final evaluation each score a policy with ``num_eval_envs`` episodes (16 in
the ``fast`` preset): a standard error of tens to hundreds near the solve threshold, where one
episode that falls moves the mean by hundreds. ``evaluate`` loads the policy of a pretrain run
(the LLP: its actor and observation statistics) or of a transfer run (one method's params for a
direction and seed), as ``hyperjax render`` does, and plays ``--episodes`` deterministic episodes
(no exploration noise) of the run's episode length in one vmapped ``lax.scan``, from initial
states drawn with ``PRNGKey(--episode-seed)``: the same states for every policy scored, so two
seeds, methods or runs compare paired. Each episode's return, length, mean speed and mean
velocity along the task direction are counted as the trainer's evaluation counts them (rewards
until the first terminal step; a truncated episode runs the full length). One line per policy on
stdout; ``--json`` also writes every episode's numbers. ``--run-states`` scores a pretrain run's
policy from its final evaluation's initial states instead: the run's own eval envs' first states
(its ``num_eval_envs`` episodes), or with ``final_eval_envs`` N the N of ``--episodes N``. That is
the run's final evaluation again on the CPU, a check that the saved policy is the one the run
scored. Not exactly on a GPU, where ``evaluate``'s program and the trainer's round differently and
an Ant episode is chaotic (-42.8 and -4.3 from two runs' 256-episode final evaluations on an H200,
BENCHMARKS.md "Fifty-ninth GPU session"), nor on another backend.

``--run`` takes several runs, and ``--seed-index all`` every seed of each: runs alike but for
their seed (the same config, method and episode length) share one compiled program; ``--precision
highest`` traces the policy and the env step with float32 dots (on an H100 JAX's default lets
XLA compute a float32 dot in TF32), as the trainer's ``--eval-precision highest`` does.
"""

from __future__ import annotations

import json
import os
import sys
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hyperjax import runio
from hyperjax.config import MAX_FINAL_EVAL_ENVS
from hyperjax.train import FINAL_EVAL_SEED, at_precision, episode_keys, episode_sums, init_keys

MAX_EPISODES = MAX_FINAL_EVAL_ENVS
DEFAULT_EPISODES = 256
PRECISIONS = ("default", "highest")


class Scores(NamedTuple):
  """Per-episode numbers of one policy (arrays of shape (episodes,))."""
  ret: np.ndarray            # sum of rewards up to and including the first terminal step
  length: np.ndarray         # steps counted (the episode length unless it terminated)
  speed: np.ndarray          # mean planar speed over the counted steps
  task_velocity: np.ndarray  # mean velocity along the task direction over the counted steps

  def summary(self, steps: int) -> dict:
    """Mean return, its standard error (ddof 1; 0 for one episode), min, max, mean length, how
    many episodes ended before ``steps``, mean speed and task velocity."""
    n = self.ret.shape[0]
    ret = self.ret.astype(np.float64)
    return dict(episodes=int(n), mean_return=float(ret.mean()),
                stderr=float(ret.std(ddof=1) / np.sqrt(n)) if n > 1 else 0.0,
                min_return=float(ret.min()), max_return=float(ret.max()),
                mean_length=float(self.length.mean()),
                ended_early=int(np.sum(self.length < steps)),
                speed=float(self.speed.mean()), task_velocity=float(self.task_velocity.mean()))


def make_scores(env, policy, steps: int, precision: str = "default"):
  """A jitted ``scores_fn(params, frozen, obs_stats, task, keys) -> (ret, length, speed,
  task_velocity)``, each of shape ``keys.shape[:1]``: one deterministic episode of ``steps``
  steps of the unwrapped env (``envs.episode_env``: no time limit, no auto-reset) per key, from
  ``env.reset(key, task)``, its sums masked after the first terminal step
  (``train.episode_sums``, as in the trainer's final evaluation). ``precision``: ``highest``
  traces the policy and the env step with float32 dots."""
  from hyperjax.envs import episode_env
  if steps <= 0:
    raise ValueError(f"--steps must be positive, got {steps}")
  base = episode_env(env)
  apply = at_precision(precision, policy.apply)
  step = at_precision(precision, base.step)

  def one(params, frozen, obs_stats, task, key):
    act = lambda obs: apply(params, frozen, obs, obs_stats)
    ret, speed, task_vel, length = episode_sums(step, act, base.reset(key, task), steps)
    counted = jnp.maximum(length, 1.0)
    return ret, length, speed / counted, task_vel / counted

  return jax.jit(jax.vmap(one, in_axes=(None, None, None, None, 0)))


def run_eval_keys(cfg, seed: int) -> jax.Array:
  """The keys of a pretrain run's final evaluation's first states: with ``final_eval_envs`` N
  ``episode_keys(FINAL_EVAL_SEED, N)``, else those it drew its eval envs' from (``train.init_keys``
  of the seed's key, ``PRNGKey(seed)`` as ``commands`` makes it). Scored from them on the CPU, a
  run's policy gives its final evaluation again."""
  if cfg.final_eval_envs:
    return episode_keys(FINAL_EVAL_SEED, cfg.final_eval_envs)
  return init_keys(cfg, jax.random.PRNGKey(seed))[1][cfg.num_envs:]


def _seed_indices(text: str, run_dir: str) -> list[int]:
  if text.strip().lower() == "all":
    meta = runio.read_config(run_dir)
    seeds = meta.get("seeds")
    if not seeds:   # an older pretrain run: as many seeds as its LLP holds
      from hyperjax import checkpoint
      _, frozen = checkpoint.load_llp(run_dir)
      seeds = range(len(jax.tree.leaves(frozen)[0]))
    return list(range(len(seeds)))
  try:
    return [int(text)]
  except ValueError:
    raise ValueError(f"--seed-index must be an integer or all, got {text!r}") from None


def evaluate_command(args, log=print) -> list[dict]:
  """``hyperjax evaluate`` (module docstring): a line per policy; returns their summaries (each
  with its method, direction, seed and, with --json, its episodes)."""
  from hyperjax.render import load_run_policy
  from hyperjax.envs import task_vector
  run_states = getattr(args, "run_states", False)
  if run_states and args.episodes is not None:
    raise ValueError("--run-states scores the run's final evaluation's episodes: drop --episodes")
  episodes = DEFAULT_EPISODES if args.episodes is None else args.episodes
  if not 1 <= episodes <= MAX_EPISODES:
    raise ValueError(f"--episodes must be between 1 and {MAX_EPISODES}, got {episodes}")
  if args.steps is not None and args.steps <= 0:
    raise ValueError(f"--steps must be positive, got {args.steps}")
  if args.precision not in PRECISIONS:
    raise ValueError(f"--precision must be one of {', '.join(PRECISIONS)}, got "
                     f"{args.precision!r}")
  runs = [args.run] if isinstance(args.run, str) else list(args.run)
  if not runs or not all(r.strip() for r in runs):   # `make evaluate` without RUN=
    raise ValueError("--run is empty: name a pretrain or transfer run directory "
                     "(make evaluate RUN=runs/<run>)")
  if args.json:
    folder = os.path.dirname(os.path.abspath(args.json))
    if not os.path.isdir(folder):
      raise ValueError(f"--json {args.json}: its folder {folder} does not exist")
  specs = []
  for name in runs:   # every policy loaded (and every bad input found) before anything runs
    run = name
    if runio.is_archive(run):   # a packed pretrain run (docs/*/pre.tgz): unpacked for the process
      run = runio.unpack_llp_archive(run, option="--run")
    indices = _seed_indices(str(args.seed_index), run) if os.path.isfile(
        os.path.join(run, "config.json")) else [0]
    specs += [(name, load_run_policy(run, args.method, args.dir, i)) for i in indices]
  if run_states and (args.dir is not None
                     or any(spec.method != "pretrain" for _, spec in specs)):
    raise ValueError("--run-states applies to a pretrain run's own task: drop --dir, or score "
                     "a transfer run with --episodes")
  keys = episode_keys(args.episode_seed, episodes)
  programs = {}   # one compiled program per rollout (runs alike but for their seed share one)
  out = []
  for run, spec in specs:
    steps = spec.cfg.episode_length if args.steps is None else args.steps
    same = json.dumps(dict(spec.cfg.to_dict(), seed=None, method=spec.method, steps=steps),
                      sort_keys=True, default=str)
    if same not in programs:
      programs[same] = make_scores(spec.env, spec.policy, steps, args.precision)
    scores_fn = programs[same]
    direction = None if spec.direction == "any" else spec.direction
    task = jnp.asarray(task_vector(direction))
    if spec.note:
      print(f"[evaluate] note: {spec.note}", file=sys.stderr)
    stats = spec.obs_stats if spec.cfg.obs_norm else None
    if run_states:
      keys = run_eval_keys(spec.cfg, spec.seed)
    ret, length, speed, task_vel = jax.device_get(
        scores_fn(spec.params, spec.frozen, stats, task, keys))
    scores = Scores(*(np.asarray(x) for x in (ret, length, speed, task_vel)))
    s = dict(run=run, method=spec.method, direction=spec.direction, seed=spec.seed,
             steps=steps, **scores.summary(steps))
    log((f"{run}: " if len(runs) > 1 else "")
        + f"{spec.method}, direction {spec.direction}, seed {spec.seed}: return "
        f"{s['mean_return']:.1f} +- {s['stderr']:.1f} (s.e.) over {s['episodes']} episodes "
        f"(min {s['min_return']:.1f}, max {s['max_return']:.1f}), length "
        f"{s['mean_length']:.1f}/{steps}, {s['ended_early']} ended early, speed "
        f"{s['speed']:.3f}, task velocity {s['task_velocity']:.3f}")
    if args.json:
      s["episode_returns"] = [float(x) for x in scores.ret]
      s["episode_lengths"] = [int(x) for x in scores.length]
    out.append(s)
  if args.json:
    with open(args.json, "w") as f:
      json.dump(dict(runs=runs, episodes=None if run_states else episodes,
                     episode_seed=None if run_states else args.episode_seed,
                     run_states=run_states, precision=args.precision, policies=out), f, indent=1)
  return out
