"""Twin-critic DDPG: losses and one gradient update, shared by every policy the trainer serves.

A *policy* says which parameters are trained and how the env action is computed from them:
the plain LLP actor (pretraining, fine-tuning, scratch) or the HLP hypernetwork driving a frozen
LLP (``hyperjax.transfer``). The critics always judge the env action, Q(s, a_env).

Equations (paper section 3.1; STYLE 9):
- eq. 1, critic j: ``L_j = mean((Q_j(s, a) - y)^2)``,
  ``y = r + gamma * (1 - terminated) * min_j Qbar_j(s', pibar(s') + eps)``, with TD3's target
  smoothing noise ``eps``; with n-step returns ``r`` is the n-step discounted reward sum and
  ``gamma`` becomes ``gamma^m`` (see ``buffer.Batch``). Truncated transitions are bootstrapped.
- eq. 2 / eq. 4, actor: ascend ``mean_j mean Q_j(s, pi(s))`` w.r.t. the trained parameters only
  (for the HLP: ``Q(s, pi(s; theta_pi, mu(s; theta_mu)))`` w.r.t. ``theta_mu``).
- ``actor_anchor`` > 0 (transfer only, off by default): the actor loss of TD3+BC (Fujimoto &
  Gu, 2021) with the frozen LLP's action as the behaviour, ``-mean Q / sg(mean |Q|) +
  actor_anchor * mean((pi(s) - pi_LLP(s))^2)``; ``actor_anchor_decay_steps`` lowers the weight
  linearly to 0 over that many env steps. The config's weight > 0 builds this form into the
  program; the weight itself is traced (``hp.actor_anchor``), so one program trains several
  weights under vmap. A run whose weight is 0 in such a program gets eq. 2 / eq. 4's loss,
  ``-mean Q`` (the scale is 1 there, the anchor's term 0).
- targets: Polyak averaging, ``optax.incremental_update``.
- ``critic_atoms`` > 0 (off by default): distributional critics (C51, as in FastTD3). Each
  critic predicts a categorical distribution over ``critic_atoms`` evenly spaced returns in
  ``[critic_v_min, critic_v_max]`` and Q is its mean. Eq. 1 becomes a cross-entropy. Its target
  is the distribution of ``r + discount * z`` projected back onto the support (``networks.
  project_categorical``), taken from the target critic whose mean is lower (the clipped double
  Q, per sample). The actor ascends the critics' mean Q as before.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from hyperjax import networks
from hyperjax.buffer import Batch
from hyperjax.normalize import RunningStats, init_stats, normalize


class Policy(NamedTuple):
  """What differs between pretraining, fine-tuning and the HLP (DESIGN: one trainer)."""
  init: Callable        # (key, frozen) -> trainable params
  apply: Callable       # (params, frozen, obs, obs_stats | None) -> env action in [-1, 1]
  init_obs_stats: Callable  # (frozen) -> RunningStats: where observation statistics start
  trainable: bool = True    # False: evaluated only (zero-shot)
  anchor: Callable | None = None   # (frozen, obs) -> the frozen LLP's own env action (transfer)


def make_actor_policy(obs_size: int, action_size: int, hidden, use_layer_norm: bool,
                      from_llp: bool = False) -> Policy:
  """The plain actor pi(s). ``from_llp``: start from ``frozen['actor']`` (fine-tuning)."""

  def init(key, frozen):
    if from_llp:
      return jax.tree.map(jnp.array, frozen["actor"])
    return networks.actor_init(key, obs_size, action_size, hidden, use_layer_norm)

  def apply(params, frozen, obs, obs_stats):
    return networks.actor_apply(params, normalize(obs_stats, obs))

  def init_obs_stats(frozen):
    if from_llp:
      return jax.tree.map(jnp.array, frozen["obs_stats"])
    return init_stats(obs_size)

  return Policy(init, apply, init_obs_stats)


@struct.dataclass
class LearnerState:
  policy: Any
  policy_target: Any
  critic: Any
  critic_target: Any
  policy_opt: Any
  critic_opt: Any
  obs_stats: RunningStats
  updates: jax.Array   # critic updates done


def make_optimizer(max_grad_norm: float) -> optax.GradientTransformation:
  """Adam's direction, optionally after global-norm clipping; the traced lr is applied after."""
  if max_grad_norm > 0:
    return optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.scale_by_adam())
  return optax.scale_by_adam()


def critic_support(cfg) -> jax.Array | None:
  """The atoms of a distributional critic's return distribution, or None (a scalar critic)."""
  return (jnp.linspace(cfg.critic_v_min, cfg.critic_v_max, cfg.critic_atoms, dtype=jnp.float32)
          if cfg.critic_atoms else None)


def make_q_values(cfg) -> Callable:
  """``q_values(critic_params, obs, action)``: Q_j(s, a) of every critic j, shape
  ``(num_critics, batch)``, a distributional critic's mean; ``obs`` already normalised."""
  dtype = jnp.dtype(cfg.critic_dtype)
  support = critic_support(cfg)

  def q_values(critic_params, obs, action):
    if support is None:
      return networks.critic_apply(critic_params, obs, action, dtype)
    logits = networks.critic_outputs(critic_params, obs, action, dtype)
    return jnp.sum(jax.nn.softmax(logits, axis=-1) * support, axis=-1)

  return q_values


def make_losses(cfg, policy: Policy):
  """Returns ``(critic_loss_fn, actor_loss_fn)`` for this config and policy."""
  dtype = jnp.dtype(cfg.critic_dtype)
  support = critic_support(cfg)
  q_values = make_q_values(cfg)

  def stats_of(learner):
    return learner.obs_stats if cfg.obs_norm else None

  def mean_of(probs):
    """The mean return of categorical distributions over the support (last axis)."""
    return jnp.sum(probs * support, axis=-1)

  def critic_loss_fn(critic_params, learner: LearnerState, frozen, batch: Batch, hp, key):
    """Eq. 1 summed over the twin critics; returns (loss, metrics)."""
    stats = stats_of(learner)
    next_action = policy.apply(learner.policy_target, frozen, batch.next_obs, stats)
    noise = jnp.clip(hp.target_noise * jax.random.normal(key, next_action.shape),
                     -hp.target_noise_clip, hp.target_noise_clip)
    next_action = jnp.clip(next_action + noise, -1.0, 1.0)
    next_obs, obs = normalize(stats, batch.next_obs), normalize(stats, batch.obs)
    if support is None:
      next_q = networks.critic_apply(learner.critic_target, next_obs, next_action, dtype).min(axis=0)
      target = jax.lax.stop_gradient(hp.reward_scale * batch.reward + batch.discount * next_q)
      q = networks.critic_apply(critic_params, obs, batch.action, dtype)
      loss = jnp.mean(jnp.square(q - target), axis=-1).sum()
      return loss, {"critic_loss": loss, "q": q.mean(), "target_q": target.mean()}
    next_probs = jax.nn.softmax(
        networks.critic_outputs(learner.critic_target, next_obs, next_action, dtype), axis=-1)
    lower = jnp.argmin(mean_of(next_probs), axis=0)   # per sample: the clipped double Q
    next_probs = jnp.take_along_axis(next_probs, lower[None, :, None], axis=0)[0]
    values = hp.reward_scale * batch.reward[:, None] + batch.discount[:, None] * support
    target = jax.lax.stop_gradient(networks.project_categorical(values, next_probs, support))
    log_probs = jax.nn.log_softmax(networks.critic_outputs(critic_params, obs, batch.action,
                                                           dtype), axis=-1)
    loss = -jnp.mean(jnp.sum(target * log_probs, axis=-1), axis=-1).sum()
    return loss, {"critic_loss": loss, "q": mean_of(jnp.exp(log_probs)).mean(),
                  "target_q": mean_of(target).mean()}

  if cfg.actor_anchor > 0 and policy.trainable and policy.anchor is None:
    raise ValueError("actor_anchor needs a policy that starts from a frozen LLP (transfer "
                     "with --method hlp or finetune)")

  def actor_loss_fn(policy_params, learner: LearnerState, frozen, batch: Batch, hp):
    """Eq. 2 (LLP) / eq. 4 (HLP): minus the critics' mean value of the policy's env action.
    With ``actor_anchor`` (TD3+BC's form): that value over its mean magnitude (no gradient
    through the scale), plus the weight ``hp.actor_anchor`` times the mean squared distance of
    the action from the frozen LLP's; at weight 0, the plain loss."""
    stats = stats_of(learner)
    action = policy.apply(policy_params, frozen, batch.obs, stats)
    q = q_values(learner.critic, normalize(stats, batch.obs), action)
    loss = -q.mean()
    if cfg.actor_anchor > 0:
      weight = hp.actor_anchor
      scale = jnp.where(weight > 0, jnp.maximum(jnp.abs(q).mean(), 1e-6), 1.0)
      scale = jax.lax.stop_gradient(scale)
      llp_action = jax.lax.stop_gradient(policy.anchor(frozen, batch.obs))
      if cfg.anchor_decay_updates:   # linearly to 0 over the first anchor_decay_updates updates
        left = 1.0 - learner.updates.astype(jnp.float32) / cfg.anchor_decay_updates
        weight = weight * jnp.clip(left, 0.0, 1.0)
      loss = loss / scale + weight * jnp.mean(jnp.square(action - llp_action))
    return loss, {"actor_loss": loss}

  return critic_loss_fn, actor_loss_fn


def _sgd_step(tx, params, opt_state, grads, lr, flat=False):
  """One Adam step; ``flat``: on the parameters raveled into one vector (``opt_state`` is then
  the flat vector's): elementwise, so the same arithmetic in a few kernels instead of one per
  parameter array (on a GPU each is a launch of a tiny kernel)."""
  if flat:
    p, unravel = ravel_pytree(params)
    updates, opt_state = tx.update(ravel_pytree(grads)[0], opt_state, p)
    return unravel(p - lr * updates), opt_state
  updates, opt_state = tx.update(grads, opt_state, params)
  params = jax.tree.map(lambda p, u: p - lr * u, params, updates)
  return params, opt_state


def _polyak(new, old, tau, flat=False):
  """``optax.incremental_update``: ``tau * new + (1 - tau) * old``; ``flat`` as in ``_sgd_step``."""
  if not flat:
    return optax.incremental_update(new, old, tau)
  flat_old, unravel = ravel_pytree(old)
  return unravel(optax.incremental_update(ravel_pytree(new)[0], flat_old, tau))


def make_update(cfg, policy: Policy):
  """One twin-critic DDPG update: critics every call; actor and targets every policy_delay."""
  critic_loss_fn, actor_loss_fn = make_losses(cfg, policy)
  tx = make_optimizer(cfg.max_grad_norm)
  flat = cfg.flat_optimizer
  opt_init = (lambda params: tx.init(ravel_pytree(params)[0])) if flat else tx.init

  def init_learner(key, frozen, critic_params) -> LearnerState:
    params = policy.init(key, frozen)
    return LearnerState(
        policy=params, policy_target=jax.tree.map(jnp.array, params),
        critic=critic_params, critic_target=jax.tree.map(jnp.array, critic_params),
        policy_opt=opt_init(params), critic_opt=opt_init(critic_params),
        obs_stats=policy.init_obs_stats(frozen), updates=jnp.zeros((), jnp.int32))

  def update(learner: LearnerState, frozen, batch: Batch, hp, key, do_actor=None):
    """``do_actor``: None decides from the update counter (``lax.cond``); True/False is a static
    schedule (no device-side branch: the trainer uses it when updates_per_step is a multiple of
    policy_delay, which gives the same sequence of updates)."""
    with jax.named_scope("critic_grad"):   # named scopes: the profile's groups
      (_, critic_metrics), grads = jax.value_and_grad(critic_loss_fn, has_aux=True)(
          learner.critic, learner, frozen, batch, hp, key)
    with jax.named_scope("critic_adam"):
      critic, critic_opt = _sgd_step(tx, learner.critic, learner.critic_opt, grads, hp.critic_lr,
                                     flat)
    learner = learner.replace(critic=critic, critic_opt=critic_opt, updates=learner.updates + 1)

    def actor_step(learner):
      with jax.named_scope("actor_grad"):
        (loss, _), grads = jax.value_and_grad(actor_loss_fn, has_aux=True)(
            learner.policy, learner, frozen, batch, hp)
      with jax.named_scope("actor_adam"):
        params, opt = _sgd_step(tx, learner.policy, learner.policy_opt, grads, hp.actor_lr, flat)
      with jax.named_scope("polyak"):
        actor = dict(policy=params, policy_opt=opt,
                     policy_target=_polyak(params, learner.policy_target, hp.tau, flat))
        on = jnp.ones(())
        if cfg.critic_warmup_updates:
          # The critic warm-up: until its last update a select keeps the actor's state bitwise.
          live = learner.updates > cfg.critic_warmup_updates
          held = dict(policy=learner.policy, policy_opt=learner.policy_opt,
                      policy_target=learner.policy_target)
          actor = jax.tree.map(lambda new, old: jnp.where(live, new, old), actor, held)
          on = live.astype(jnp.float32)
        learner = learner.replace(
            **actor, critic_target=_polyak(learner.critic, learner.critic_target, hp.tau, flat))
      return learner, loss * on, on

    def skip(learner):
      return learner, jnp.zeros(()), jnp.zeros(())

    if policy.trainable and do_actor is None:
      due = (learner.updates - 1) % cfg.policy_delay == 0
      learner, actor_loss, actor_count = jax.lax.cond(due, actor_step, skip, learner)
    elif policy.trainable:
      learner, actor_loss, actor_count = (actor_step if do_actor else skip)(learner)
    else:
      learner, actor_loss, actor_count = skip(learner)
      learner = learner.replace(critic_target=_polyak(learner.critic, learner.critic_target,
                                                      hp.tau, flat))
    metrics = dict(critic_metrics, actor_loss=actor_loss, actor_updates=actor_count)
    return learner, metrics

  return init_learner, update
