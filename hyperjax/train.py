"""The trainer: one compiled program, ``train(key, hparams, frozen) -> (state, metrics)``.

``init`` -> ``warmup`` (random actions or the initial policy's, a ``lax.scan``) -> ``lax.scan``
over evaluation chunks, each a ``lax.scan`` over iterations (one step of all envs, a buffer
write, ``updates_per_step`` gradient updates; with a critic warm-up, the actor's first updates
held) -> a final evaluation. Pure and jittable: ``jax.jit(jax.vmap(train))`` runs
many seeds, traced hyperparameters and task directions as one program. The CLI drives the same
``chunk`` function from a host loop (progress, logs, checkpoints) and gets the same numbers.

Evaluation costs no extra sequential steps: ``num_eval_envs`` eval envs are stepped in the same
batched env step as the training envs, acting deterministically with a snapshot of the policy
taken at the start of the chunk; each runs one full episode from its own fixed initial state,
drawn at init. When a chunk holds a whole episode, the eval row of chunk k scores the policy
after k chunks of learning, the first row is the jump-start (untrained or transferred policy)
and ``evaluate`` scores the final policy. A chunk shorter than an episode staggers the episodes
(``cfg.eval_groups`` = G groups of ``num_eval_envs`` envs, from the same initial states): each
chunk starts one group's episode with a new snapshot and ends the episode started G - 1 chunks
before, so chunk k's row scores the policy after k - G + 1 chunks and the first G - 1 chunks give
none (``eval_valid`` is False). Rows then come G times as often, each as soon as its episode ends.
"""

from __future__ import annotations

import inspect
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from hyperjax import networks
from hyperjax.buffer import BufferState, make_buffer
from hyperjax.config import Config, HParams
from hyperjax.ddpg import LearnerState, Policy, make_update
from hyperjax.normalize import update_stats


@struct.dataclass
class EvalState:
  """The eval episodes in flight, one entry per group (leading axis ``cfg.eval_groups``)."""
  policy: Any             # each group's policy snapshot, taken when its episode started
  obs_stats: Any          # the observation statistics of that snapshot (None without obs_norm)
  acc: dict               # return, speed and task-velocity sums, length, alive: (groups, envs)


@struct.dataclass
class TrainState:
  learner: LearnerState
  buffer: BufferState
  env_state: Any          # brax State of num_envs + eval_groups * num_eval_envs envs
  key: jax.Array
  iteration: jax.Array    # env iterations done (warm-up included)
  evaluation: EvalState


class Trainer(NamedTuple):
  init: Any       # (key, hp, frozen) -> TrainState
  warmup: Any     # (state, hp, frozen) -> TrainState
  chunk: Any      # (state, hp, frozen) -> (TrainState, metrics)
  evaluate: Any   # (state, hp, frozen) -> metrics of the current policy
  train: Any      # (key, hp, frozen) -> (TrainState, {"chunks": ..., "final": ...})


def on_gpu_stream(fn: Callable, stream: int) -> Callable:
  """``fn`` as a call that XLA runs on GPU stream ``stream`` (``jax.experimental.compute_on``).

  jax <= 0.10 spells it as a context manager around a jitted call; jax 0.11 as a function
  transform that also names the outputs' memory space (device memory here)."""
  from jax.experimental.compute_on import compute_on
  compute_type = f"gpu_stream:{stream}"
  if "out_memory_spaces" in inspect.signature(compute_on).parameters:   # jax >= 0.11
    return compute_on(fn, compute_type=compute_type, out_memory_spaces=jax.memory.Space.Device)
  fn_jit = jax.jit(fn)

  def call(*args):
    with compute_on(compute_type):
      return fn_jit(*args)

  return call


def at_precision(precision: str, fn: Callable) -> Callable:
  """``fn`` traced under ``jax.default_matmul_precision(precision)`` (read as each dot is
  traced, so it holds inside any program that traces ``fn``); ``default``: ``fn`` itself."""
  if precision == "default":
    return fn

  def traced(*args, **kwargs):
    with jax.default_matmul_precision(precision):
      return fn(*args, **kwargs)
  return traced


def episode_sums(step: Callable, act: Callable, env_state, length: int):
  """One deterministic episode of ``length`` steps from ``env_state`` (one env or a batch:
  ``step(env_state, act(env_state.obs))``), in one ``lax.scan``: the sums of the reward, the speed
  and the task velocity, and the steps counted, each up to and including the first terminal
  step (the trainer's final evaluation and ``hyperjax evaluate``)."""
  def body(carry, _):
    env_state, ret, speed, task_vel, steps, alive = carry
    env_state = step(env_state, act(env_state.obs))
    ret = ret + alive * env_state.reward
    speed = speed + alive * env_state.metrics["speed"]
    task_vel = task_vel + alive * env_state.metrics["task_velocity"]
    steps = steps + alive
    alive = alive * (1.0 - env_state.done)
    return (env_state, ret, speed, task_vel, steps, alive), None

  zeros = jnp.zeros(jnp.shape(env_state.reward))
  carry, _ = jax.lax.scan(body, (env_state, zeros, zeros, zeros, zeros, zeros + 1.0), None,
                          length=length)
  return carry[1:5]


# The episode seed of a final evaluation with ``final_eval_envs``: `hyperjax evaluate`'s default
# ``--episode-seed``, so that its ``--episodes N`` plays the same initial states.
FINAL_EVAL_SEED = 0


def episode_keys(seed: int, episodes: int) -> jax.Array:
  """The initial states' keys of ``hyperjax evaluate`` and of a final evaluation with
  ``final_eval_envs``: episode i starts from ``jax.random.split(PRNGKey(seed), episodes)[i]``.
  With JAX's default threefry (``jax_threefry_partitionable``) the first k of n keys are the k of
  ``episodes=k``: more episodes add to fewer, the first ones' initial states unchanged. Not
  their returns on Ant: a batch of another size rounds differently and a 1,000-step episode is
  chaotic (250 of 256 episodes differ on the CPU, BENCHMARKS.md "Fifty-eighth GPU session")."""
  return jax.random.split(jax.random.PRNGKey(seed), episodes)


def init_keys(cfg: Config, key):
  """``init``'s split of a run's key: (the carry's key, the envs' reset keys: ``num_envs``
  training envs' then ``num_eval_envs`` eval envs', the policy's key, the critics' key).
  ``hyperjax evaluate --run-states`` finds a run's eval states here."""
  key, key_env, key_policy, key_critic = jax.random.split(key, 4)
  return key, jax.random.split(key_env, cfg.num_envs + cfg.num_eval_envs), key_policy, key_critic


def _eval_metrics(ret, speed_sum, task_vel_sum, length):
  n = ret.shape[0]
  stderr = jnp.std(ret, ddof=1) / jnp.sqrt(n) if n > 1 else jnp.zeros(())
  steps = jnp.maximum(length, 1.0)
  return dict(eval_return=ret.mean(), eval_return_stderr=stderr,
              eval_speed=(speed_sum / steps).mean(),
              eval_task_velocity=(task_vel_sum / steps).mean(), eval_length=length.mean())


def _tree_finite(tree) -> jax.Array:
  leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)
            if jnp.issubdtype(x.dtype, jnp.floating)]
  return jnp.all(jnp.stack(leaves)) if leaves else jnp.ones((), bool)


def make_learn(cfg: Config, policy: Policy, buffer, update, static_delay: bool = True,
               presample: bool | None = None):
  """``learn(learner, buffer_state, frozen, hp, key) -> (learner, metrics)``: the
  ``updates_per_step`` gradient updates of one iteration, each on its own sampled batch.

  With ``static_delay`` and ``updates_per_step`` a multiple of ``policy_delay`` the actor's turns
  are fixed in the program (a scan over groups of ``policy_delay`` updates, the actor stepping
  after the first of each group) instead of a ``lax.cond`` on the update counter: the same
  sequence of updates, with no device-side branch (on a GPU a ``cond``'s predicate goes to the
  host). Metrics are stacked over the updates.

  ``presample``: the buffer does not change during an iteration's updates, so all of their
  batches are drawn before the first, as one ``vmap`` of ``buffer.sample`` over the updates'
  keys: the same batches bitwise as drawing each inside its update (``presample=False``), in
  one set of gathers instead of one per update (on a GPU each gather is a kernel launch).
  None: ``cfg.presample``.
  """
  presample = cfg.presample if presample is None else presample
  steps, delay = cfg.updates_per_step, cfg.policy_delay
  static = static_delay and policy.trainable and steps % delay == 0

  def draw(buffer_state, pending, hp, key):
    key_sample, key_loss = jax.random.split(key)
    with jax.named_scope("sample"):   # named scopes: the profile's groups (trace_summary.py)
      return buffer.sample(buffer_state, key_sample, hp.gamma, pending), key_loss

  def learn(learner, buffer_state, frozen, hp, key, pending=None):
    """``pending``: a transition to sample as if written (``buffer.sample``'s)."""
    keys = jax.random.split(key, steps)
    # xs, one entry per update: (batch, loss key) drawn now, or the key to draw them from.
    xs = jax.vmap(lambda k: draw(buffer_state, pending, hp, k))(keys) if presample else keys

    def one_update(learner, x, do_actor=None):
      batch, key_loss = x if presample else draw(buffer_state, pending, hp, x)
      return update(learner, frozen, batch, hp, key_loss, do_actor)

    if not static:
      return jax.lax.scan(one_update, learner, xs, unroll=min(cfg.update_unroll, steps))

    def group(learner, group_xs):
      out = []
      for j in range(delay):
        learner, m = one_update(learner, jax.tree.map(lambda x: x[j], group_xs), j == 0)
        out.append(m)
      return learner, jax.tree.map(lambda *ms: jnp.stack(ms), *out)

    grouped = jax.tree.map(lambda x: x.reshape((steps // delay, delay) + x.shape[1:]), xs)
    learner, metrics = jax.lax.scan(group, learner, grouped,
                                    unroll=min(cfg.update_unroll, steps // delay))
    return learner, jax.tree.map(lambda x: x.reshape((steps,) + x.shape[2:]), metrics)

  return learn


def make_train(cfg: Config, env, policy: Policy, static_delay: bool = True,
               presample: bool | None = None) -> Trainer:
  """Closes over the static config, the (single, unbatched) env and the policy.
  ``static_delay``, ``presample``: see ``make_learn`` (False keeps the ``lax.cond`` schedule /
  the per-update sampling; None: ``cfg.presample``)."""
  num_envs, num_eval, groups = cfg.num_envs, cfg.num_eval_envs, cfg.eval_groups
  num_eval_all = groups * num_eval
  obs_size, action_size = env.observation_size, env.action_size
  buffer = make_buffer(cfg.buffer_size, num_envs, obs_size, action_size, cfg.batch_size,
                       cfg.n_step)
  init_learner, update = make_update(cfg, policy)
  learn = make_learn(cfg, policy, buffer, update, static_delay, presample)
  reset_fn = jax.vmap(env.reset, in_axes=(0, None))
  # One env's step under jit, so JAX traces MJX's step once and reuses that trace in the warm-up,
  # the chunk and the evaluation (the same avals per env): tracing MJX is half of lowering the
  # four programs. XLA inlines the call; the numbers are the same.
  step_fn = jax.vmap(jax.jit(env.step))
  # The deterministic evaluation at ``eval_precision``: its policy's forward passes and, stepped
  # apart from the training envs' (``eval_step``), its envs' physics.
  eval_apply = at_precision(cfg.eval_precision, policy.apply)
  eval_apart = cfg.eval_step == "apart" or cfg.eval_precision != "default"
  eval_step_fn = (step_fn if cfg.eval_precision == "default"
                  else jax.vmap(jax.jit(at_precision(cfg.eval_precision, env.step))))
  stats_of = (lambda learner: learner.obs_stats) if cfg.obs_norm else (lambda learner: None)

  def init(key, hp: HParams, frozen) -> TrainState:
    key, env_keys, key_policy, key_critic = init_keys(cfg, key)
    env_state = reset_fn(env_keys, hp.task)
    if groups > 1:   # every group of eval envs starts its episodes from the same first states
      env_state = jax.tree.map(
          lambda x: jnp.concatenate([x[:num_envs]] + [x[num_envs:]] * groups), env_state)
    critic = networks.critic_init(key_critic, obs_size, action_size, cfg.critic_hidden,
                                  cfg.layer_norm, num_atoms=cfg.critic_atoms)
    learner = init_learner(key_policy, frozen, critic)
    stack = lambda tree: jax.tree.map(lambda x: jnp.stack([x] * groups), tree)
    zeros = jnp.zeros((groups, num_eval))
    evaluation = EvalState(stack(learner.policy), stack(stats_of(learner)),
                           dict(ret=zeros, speed=zeros, task_vel=zeros, length=zeros,
                                alive=zeros))
    return TrainState(learner, buffer.init(), env_state, key, jnp.zeros((), jnp.int32),
                      evaluation)

  def with_stats(learner, env_state):
    """The observation statistics updated with the training envs' observations before a step."""
    if cfg.obs_norm:
      return learner.replace(obs_stats=update_stats(learner.obs_stats, env_state.obs[:num_envs]))
    return learner

  def transition(env_state, next_env_state, action) -> dict:
    return dict(obs=env_state.obs[:num_envs], action=action[:num_envs],
                reward=next_env_state.reward[:num_envs],
                next_obs=next_env_state.info["final_obs"][:num_envs],
                terminated=next_env_state.info["terminated"][:num_envs],
                done=next_env_state.done[:num_envs])

  def add(buffer_state, env_state, next_env_state, action):
    return buffer.add(buffer_state, transition(env_state, next_env_state, action))

  def add_after(buffer_state, row: dict, metrics) -> BufferState:
    """Writes ``row`` once the updates have read the buffer: each written value depends on
    their critic loss (times 0, NaN and inf mapped to finite first), so XLA must order the
    updates' reads before the write and can write the arrays in place. Adding that 0 leaves
    every value as it was (a -0.0 becomes +0.0)."""
    after = 0.0 * jnp.nan_to_num(jnp.sum(metrics["critic_loss"]))
    return buffer.add(buffer_state, {k: v + after.astype(v.dtype) for k, v in row.items()})

  def write(state: TrainState, env_state, next_env_state, action) -> TrainState:
    return state.replace(learner=with_stats(state.learner, env_state),
                         buffer=add(state.buffer, env_state, next_env_state, action),
                         env_state=next_env_state, iteration=state.iteration + 1)

  # The env step as a call XLA puts on GPU stream 1 (``compute_on``; ignored off a GPU).
  chunk_step = on_gpu_stream(step_fn, 1) if cfg.env_overlap == "stream" else step_fn

  def noise_std(hp: HParams):
    if num_envs == 1:
      return hp.expl_noise[None]
    frac = jnp.arange(num_envs, dtype=jnp.float32) / (num_envs - 1)
    return hp.expl_noise_min + (hp.expl_noise - hp.expl_noise_min) * frac

  def warmup(state: TrainState, hp: HParams, frozen) -> TrainState:
    """``warmup_iters`` steps of the warm-up's actions (uniform random, or the initial policy's
    with the training envs' exploration noise): fills the buffer and the obs statistics. The
    eval envs' actions are uniform either way (their episodes restart with the first chunk)."""
    std = noise_std(hp)[:, None]

    def body(state, _):
      key, key_action = jax.random.split(state.key)
      action = jax.random.uniform(key_action, (num_envs + num_eval_all, action_size),
                                  minval=-1.0, maxval=1.0)
      if cfg.warmup_actions == "policy":
        own = policy.apply(state.learner.policy, frozen, state.env_state.obs[:num_envs],
                           stats_of(state.learner))
        noise = std * jax.random.normal(jax.random.fold_in(key_action, 1), own.shape)
        action = action.at[:num_envs].set(jnp.clip(own + noise, -1.0, 1.0))
      next_env_state = step_fn(state.env_state, action)
      return write(state.replace(key=key), state.env_state, next_env_state, action), None

    state, _ = jax.lax.scan(body, state, None, length=cfg.warmup_iters)
    return state

  def reset_eval_envs(env_state, group=None):
    """Puts the eval envs back at their own first states (drawn at init): every eval point scores
    the policy from the same ``num_eval_envs`` initial states, and no reset is compiled here.
    ``group``: only that group's envs (a traced index; None: all)."""
    info = env_state.info
    if group is None:
      def back(first, current):
        return current.at[num_envs:].set(first[num_envs:])
    else:
      mask = jnp.arange(num_eval_all) // num_eval == group

      def back(first, current):
        m = mask.reshape(mask.shape + (1,) * (current.ndim - 1))
        return current.at[num_envs:].set(jnp.where(m, first[num_envs:], current[num_envs:]))
    pipeline_state = jax.tree.map(back, info["first_pipeline_state"], env_state.pipeline_state)
    info = dict(info, steps=back(jnp.zeros_like(info["steps"]), info["steps"]))
    if "first_task" in info:   # tasks drawn per episode (envs.multitask): back to the first too
      info["task"] = back(info["first_task"], info["task"])
    return env_state.replace(pipeline_state=pipeline_state,
                             obs=back(info["first_obs"], env_state.obs), info=info)

  def eval_actions(evaluation: EvalState, frozen, obs):
    """Each group's snapshot acting deterministically on its eval envs' observations."""
    if groups == 1:   # the one snapshot as it is: no vmap over a size-1 axis in the program
      first = lambda tree: jax.tree.map(lambda x: x[0], tree)
      return eval_apply(first(evaluation.policy), frozen, obs, first(evaluation.obs_stats))
    act = jax.vmap(eval_apply, in_axes=(0, None, 0, 0))
    obs = obs.reshape((groups, num_eval) + obs.shape[1:])
    action = act(evaluation.policy, frozen, obs, evaluation.obs_stats)
    return action.reshape((num_eval_all,) + action.shape[2:])

  def chunk(state: TrainState, hp: HParams, frozen):
    """Evaluation chunk: ``iters_per_chunk`` iterations; eval envs run their episodes alongside
    (one group's starts now with a snapshot of the policy, one group's ends with the chunk)."""
    key = state.key
    chunks_done = (state.iteration - cfg.warmup_iters) // cfg.iters_per_chunk
    start, end = (0, 0) if groups == 1 else (chunks_done % groups, (chunks_done + 1) % groups)
    env_state = reset_eval_envs(state.env_state, None if groups == 1 else start)
    ev = state.evaluation
    snapshot = lambda snaps, now: jax.tree.map(lambda a, x: a.at[start].set(x), snaps, now)
    acc = {k: v.at[start].set(1.0 if k == "alive" else 0.0) for k, v in ev.acc.items()}
    evaluation = EvalState(snapshot(ev.policy, state.learner.policy),
                           snapshot(ev.obs_stats, stats_of(state.learner)), acc)
    std = noise_std(hp)[:, None]

    def iteration(carry, _):
      state, sums = carry
      key, key_noise, key_updates = jax.random.split(state.key, 3)
      obs = state.env_state.obs
      with jax.named_scope("act"):
        action = policy.apply(state.learner.policy, frozen, obs[:num_envs],
                              stats_of(state.learner))
        action = jnp.clip(action + std * jax.random.normal(key_noise, action.shape), -1.0, 1.0)
        eval_action = eval_actions(state.evaluation, frozen, obs[num_envs:])
        action = jnp.concatenate([action, eval_action])
      # The observation statistics take this step's observations before the updates. "off": the
      # updates sample the buffer as if this step's transitions were written (learn's
      # ``pending``: the same batches bitwise as writing first). Otherwise they sample the buffer
      # as it was before this step, so nothing they do waits for the env step (with "stream"
      # the two may run side by side on a GPU). Either way the transitions are written after
      # the updates' reads (``add_after``), so XLA writes the buffer in place: on the CPU, with
      # the write first, it copied four of its six arrays every iteration (the ``cpu`` preset's
      # chunk 14.2 s against 10.8 s now, the same numbers).
      learner = with_stats(state.learner, state.env_state)
      with jax.named_scope("env_step"):
        if eval_apart:   # the training envs' step, then the eval envs' own
          part = lambda lo, hi: jax.tree.map(lambda x: x[lo:hi], state.env_state)
          next_env_state = jax.tree.map(
              lambda a, b: jnp.concatenate([a, b]),
              chunk_step(part(0, num_envs), action[:num_envs]),
              eval_step_fn(part(num_envs, None), action[num_envs:]))
        else:
          next_env_state = chunk_step(state.env_state, action)
      row = transition(state.env_state, next_env_state, action)
      with jax.named_scope("learn"):
        learner, metrics = learn(learner, state.buffer, frozen, hp, key_updates,
                                 row if cfg.env_overlap == "off" else None)
      with jax.named_scope("buffer_write"):
        buffer_state = add_after(state.buffer, row, metrics)
      state = state.replace(key=key, learner=learner, buffer=buffer_state,
                            env_state=next_env_state, iteration=state.iteration + 1)

      acc, alive = state.evaluation.acc, state.evaluation.acc["alive"]
      m = next_env_state.metrics
      of_eval = lambda x: x[num_envs:].reshape(groups, num_eval)
      acc = dict(ret=acc["ret"] + alive * of_eval(next_env_state.reward),
                 speed=acc["speed"] + alive * of_eval(m["speed"]),
                 task_vel=acc["task_vel"] + alive * of_eval(m["task_velocity"]),
                 length=acc["length"] + alive,
                 alive=alive * (1.0 - of_eval(next_env_state.done)))
      state = state.replace(evaluation=state.evaluation.replace(acc=acc))

      sums = dict(critic_loss=sums["critic_loss"] + metrics["critic_loss"].sum(),
                  q=sums["q"] + metrics["q"].sum(),
                  actor_loss=sums["actor_loss"] + metrics["actor_loss"].sum(),
                  actor_updates=sums["actor_updates"] + metrics["actor_updates"].sum(),
                  train_reward=sums["train_reward"] + next_env_state.reward[:num_envs].mean())
      return (state, sums), None

    zero = jnp.zeros(())
    sums = dict(critic_loss=zero, q=zero, actor_loss=zero, actor_updates=zero, train_reward=zero)
    state = state.replace(key=key, env_state=env_state, evaluation=evaluation)
    (state, sums), _ = jax.lax.scan(iteration, (state, sums), None, length=cfg.iters_per_chunk)
    acc = state.evaluation.acc
    n_updates = cfg.iters_per_chunk * cfg.updates_per_step
    metrics = _eval_metrics(acc["ret"][end], acc["speed"][end], acc["task_vel"][end],
                            acc["length"][end])
    metrics.update(
        eval_valid=chunks_done >= groups - 1,
        critic_loss=sums["critic_loss"] / n_updates, q=sums["q"] / n_updates,
        actor_loss=sums["actor_loss"] / jnp.maximum(sums["actor_updates"], 1.0),
        train_reward=sums["train_reward"] / cfg.iters_per_chunk,
        finite=(jnp.isfinite(sums["critic_loss"]) & jnp.isfinite(sums["actor_loss"])
                & _tree_finite((state.learner.policy, state.learner.critic))))
    return state, metrics

  def evaluate(state: TrainState, hp: HParams, frozen):
    """The final evaluation (and a target check's): one deterministic episode in each of the
    ``num_eval_envs`` eval envs from their own first states, or, with ``final_eval_envs`` N, in
    N envs reset here from ``episode_keys(FINAL_EVAL_SEED, N)``: the episodes ``hyperjax
    evaluate --episodes N`` plays, the same for every seed."""
    if cfg.final_eval_envs:
      env_state = reset_fn(episode_keys(FINAL_EVAL_SEED, cfg.final_eval_envs), hp.task)
    else:
      env_state = jax.tree.map(lambda x: x[num_envs:num_envs + num_eval],
                               reset_eval_envs(state.env_state))
    params, stats = state.learner.policy, stats_of(state.learner)
    act = lambda obs: eval_apply(params, frozen, obs, stats)
    return _eval_metrics(*episode_sums(eval_step_fn, act, env_state, cfg.episode_length))

  def train(key, hp: HParams, frozen):
    state = warmup(init(key, hp, frozen), hp, frozen)
    state, chunks = jax.lax.scan(lambda s, _: chunk(s, hp, frozen), state, None,
                                 length=cfg.num_chunks)
    return state, {"chunks": chunks, "final": evaluate(state, hp, frozen)}

  return Trainer(init, warmup, chunk, evaluate, train)


def chunk_start_steps(cfg: Config, k: int) -> int:
  """Env steps (training envs) done when chunk ``k`` starts (= when chunk k - 1 ends)."""
  return (cfg.warmup_iters + k * cfg.iters_per_chunk) * cfg.num_envs


def eval_env_steps(cfg: Config) -> list[int]:
  """Env steps (training envs) at which each eval row's policy snapshot was taken, final last:
  one row per chunk from chunk ``eval_groups`` on (see the module docstring), then the final."""
  rows = [chunk_start_steps(cfg, k) for k in range(cfg.num_chunks - cfg.eval_groups + 1)]
  return rows + [chunk_start_steps(cfg, cfg.num_chunks)]
