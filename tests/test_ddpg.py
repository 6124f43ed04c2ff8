"""Hand-computed twin-critic DDPG losses (eq. 1, eq. 2) and the Polyak update."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hyperjax.buffer import Batch
from hyperjax.config import make_config
from hyperjax.ddpg import LearnerState, make_actor_policy, make_losses, make_update
from hyperjax.normalize import init_stats


def _critic(w2, b2):
  # z = relu([s, a] . [1, 1]); Q = w2 * z + b2
  return {"hidden": [{"kernel": jnp.ones((2, 1)), "bias": jnp.zeros((1,))}],
          "out": {"kernel": jnp.full((1, 1), w2), "bias": jnp.full((1,), b2)}}


def _twin():
  return jax.tree.map(lambda a, b: jnp.stack([a, b]), _critic(2.0, 0.5), _critic(1.0, 0.0))


def _const_actor(value):
  # tanh(0 * h + atanh(value)) = value
  return {"hidden": [{"kernel": jnp.ones((1, 1)), "bias": jnp.zeros((1,))}],
          "out": {"kernel": jnp.zeros((1, 1)), "bias": jnp.full((1,), np.arctanh(value))}}


def _setup(**overrides):
  cfg = make_config("smoke", env="point", obs_norm=False, layer_norm=False, actor_hidden=(1,),
                    critic_hidden=(1,), target_noise=0.0, **overrides)
  policy = make_actor_policy(1, 1, (1,), False)
  learner = LearnerState(policy=_const_actor(0.5), policy_target=_const_actor(0.5),
                         critic=_twin(), critic_target=_twin(), policy_opt=None, critic_opt=None,
                         obs_stats=init_stats(1), updates=jnp.zeros((), jnp.int32))
  hp = cfg.hparams().replace(gamma=jnp.float32(0.9))
  return cfg, policy, learner, hp


def _batch(discount):
  return Batch(obs=jnp.array([[1.0]]), action=jnp.array([[0.5]]), reward=jnp.array([1.0]),
               next_obs=jnp.array([[2.0]]), discount=jnp.array([discount]))


def test_critic_loss_matches_hand_computation():
  cfg, policy, learner, hp = _setup()
  critic_loss, _ = make_losses(cfg, policy)
  # y = 1 + 0.9 * min(2 * 2.5 + 0.5, 2.5) = 3.25; Q1 = 3.5, Q2 = 1.5.
  loss, m = critic_loss(learner.critic, learner, {}, _batch(0.9), hp, jax.random.PRNGKey(0))
  np.testing.assert_allclose(loss, (3.5 - 3.25) ** 2 + (1.5 - 3.25) ** 2, rtol=1e-6)
  np.testing.assert_allclose(m["target_q"], 3.25, rtol=1e-6)


def test_terminated_transition_is_not_bootstrapped():
  cfg, policy, learner, hp = _setup()
  critic_loss, _ = make_losses(cfg, policy)
  loss, m = critic_loss(learner.critic, learner, {}, _batch(0.0), hp, jax.random.PRNGKey(0))
  np.testing.assert_allclose(m["target_q"], 1.0)
  np.testing.assert_allclose(loss, 2.5 ** 2 + 0.5 ** 2, rtol=1e-6)


def test_reward_scale_multiplies_reward_only():
  cfg, policy, learner, hp = _setup()
  critic_loss, _ = make_losses(cfg, policy)
  _, m = critic_loss(learner.critic, learner, {}, _batch(0.9), hp.replace(reward_scale=2.0),
                     jax.random.PRNGKey(0))
  np.testing.assert_allclose(m["target_q"], 2.0 + 0.9 * 2.5, rtol=1e-6)


def test_actor_loss_is_minus_mean_q():
  cfg, policy, learner, hp = _setup()
  _, actor_loss = make_losses(cfg, policy)
  loss, _ = actor_loss(learner.policy, learner, {}, _batch(0.9))
  # pi(s) = 0.5: Q1 = 2 * 1.5 + 0.5 = 3.5, Q2 = 1.5.
  np.testing.assert_allclose(loss, -(3.5 + 1.5) / 2, rtol=1e-6)


@pytest.mark.parametrize("delay", [1, 2])
def test_polyak_targets_and_policy_delay(delay):
  cfg, policy, learner, hp = _setup(policy_delay=delay)
  init_learner, update = make_update(cfg, policy)
  tau = 0.25
  hp = hp.replace(tau=jnp.float32(tau))
  key = jax.random.PRNGKey(1)
  learner = init_learner(key, {}, _twin())
  old_target = learner.critic_target
  old_policy_target = learner.policy_target
  new, metrics = update(learner, {}, _batch(0.9), hp, key)
  # First update always includes the actor step (updates 0 % delay == 0).
  expected = jax.tree.map(lambda n, o: tau * n + (1 - tau) * o, new.critic, old_target)
  jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-6), new.critic_target, expected)
  expected_pi = jax.tree.map(lambda n, o: tau * n + (1 - tau) * o, new.policy, old_policy_target)
  jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-6), new.policy_target,
               expected_pi)
  assert float(metrics["actor_updates"]) == 1.0
  # Second update: the actor moves again only without delay.
  newer, metrics = update(new, {}, _batch(0.9), hp, key)
  assert float(metrics["actor_updates"]) == (1.0 if delay == 1 else 0.0)
  moved = any(not np.array_equal(a, b) for a, b in zip(jax.tree.leaves(newer.policy),
                                                       jax.tree.leaves(new.policy)))
  assert moved == (delay == 1)
  assert int(newer.updates) == 2
