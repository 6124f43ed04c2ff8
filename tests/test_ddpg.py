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
  loss, _ = actor_loss(learner.policy, learner, {}, _batch(0.9), hp)
  # pi(s) = 0.5: Q1 = 2 * 1.5 + 0.5 = 3.5, Q2 = 1.5.
  np.testing.assert_allclose(loss, -(3.5 + 1.5) / 2, rtol=1e-6)


def test_anchored_actor_loss_and_gradient_match_hand_computation():
  # TD3+BC's form, the behaviour action -0.1 (the frozen LLP's, here a constant): pi(s) = 0.5,
  # Q1 = 3.5, Q2 = 1.5, so -mean Q / mean |Q| + 2 * (0.5 + 0.1)^2 = -1 + 0.72.
  cfg, policy, learner, hp = _setup(actor_anchor=2.0)
  anchored = policy._replace(anchor=lambda frozen, obs: jnp.full(obs.shape[:-1] + (1,), -0.1))
  _, actor_loss = make_losses(cfg, anchored)
  loss, _ = actor_loss(learner.policy, learner, {}, _batch(0.9), hp)
  np.testing.assert_allclose(loss, -1.0 + 0.72, rtol=1e-6)
  # d loss / d a = -(2 + 1) / 2 / 2.5 + 2 * 2 * 0.6 = 1.8 (no gradient through the 1 / mean |Q|
  # scale: with it the Q term's would cancel), and d a / d b_out = 1 - tanh(b)^2 = 0.75.
  grad = lambda p, h: jax.grad(lambda p: actor_loss(p, learner, {}, _batch(0.9), h)[0])(p)
  np.testing.assert_allclose(grad(learner.policy, hp)["out"]["bias"], [1.8 * 0.75], rtol=1e-5)
  # The weight is traced: one program, vmapped over weights 0, 0.5 and 2. At 0 the loss and its
  # gradient are the plain -mean Q's (-2.5; d/da = -(2 + 1) / 2 = -1.5), not -Q / mean |Q|'s.
  weights = jnp.array([0.0, 0.5, 2.0])
  hps = jax.tree.map(lambda x: jnp.broadcast_to(x, (3,) + x.shape), hp).replace(
      actor_anchor=weights)
  losses = jax.jit(jax.vmap(lambda h: actor_loss(learner.policy, learner, {}, _batch(0.9),
                                                 h)[0]))(hps)
  np.testing.assert_allclose(losses, [-2.5, -1.0 + 0.18, -1.0 + 0.72], rtol=1e-6)
  grads = jax.jit(jax.vmap(lambda h: grad(learner.policy, h)["out"]["bias"]))(hps)
  np.testing.assert_allclose(grads[:, 0], [-1.5 * 0.75, (-0.6 + 0.6) * 0.75, 1.8 * 0.75],
                             rtol=1e-5, atol=1e-7)
  plain_cfg, plain_policy, _, plain_hp = _setup()
  plain = make_losses(plain_cfg, plain_policy)[1](learner.policy, learner, {}, _batch(0.9),
                                                   plain_hp)[0]
  assert losses[0] == plain
  # actor_anchor_decay_steps=3,200 of 32 envs x 2 updates per step: the weight 2 falls to 0
  # over 200 updates, so 1 at update 100 and 0 from update 200 on.
  cfg = make_config("smoke", env="point", obs_norm=False, layer_norm=False, actor_hidden=(1,),
                    critic_hidden=(1,), target_noise=0.0, actor_anchor=2.0,
                    actor_anchor_decay_steps=3_200)
  assert cfg.anchor_decay_updates == 200
  _, decaying = make_losses(cfg, anchored)
  for updates, weight in ((0, 2.0), (100, 1.0), (200, 0.0), (900, 0.0)):
    at = learner.replace(updates=jnp.int32(updates))
    np.testing.assert_allclose(decaying(at.policy, at, {}, _batch(0.9), cfg.hparams())[0],
                               -1.0 + weight * 0.36, rtol=1e-6, atol=1e-7)
  with pytest.raises(ValueError, match=r"^actor_anchor needs a policy that starts from a frozen "
                                       r"LLP \(transfer with --method hlp or finetune\)$"):
    make_losses(cfg, policy)
  make_losses(cfg, policy._replace(trainable=False))   # zero-shot: no actor loss to anchor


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


# Distributional critics (critic_atoms > 0, C51): support [-1, 0, 1] -------------------------------

def _dist_critic(probs):
  # Output kernel 0: the logits are the bias, log(probs), whatever (s, a).
  return {"hidden": [{"kernel": jnp.ones((2, 1)), "bias": jnp.zeros((1,))}],
          "out": {"kernel": jnp.zeros((1, 3)), "bias": jnp.log(jnp.array(probs))}}


HIGH, LOW = (0.2, 0.3, 0.5), (0.5, 0.25, 0.25)   # means over [-1, 0, 1]: 0.3 and -0.25


def _dist_setup(first, second):
  cfg, policy, learner, hp = _setup(critic_atoms=3, critic_v_min=-1.0, critic_v_max=1.0)
  twin = jax.tree.map(lambda a, b: jnp.stack([a, b]), _dist_critic(first), _dist_critic(second))
  return cfg, policy, learner.replace(critic=twin, critic_target=twin), hp


def test_categorical_projection_matches_hand_computation():
  from hyperjax.networks import project_categorical
  support = jnp.array([0.0, 1.0, 2.0, 3.0])
  # 0.5 splits evenly between 0 and 1; 1.0 lands on 1; 2.75 gives 1/4 to 2 and 3/4 to 3; 5.0 and
  # -1.0 are clipped to the ends.
  probs = jnp.array([0.1, 0.2, 0.3, 0.4])
  out = project_categorical(jnp.array([0.5, 1.0, 2.75, 5.0]), probs, support)
  np.testing.assert_allclose(out, [0.05, 0.25, 0.075, 0.625], atol=1e-6)
  out = project_categorical(jnp.array([-1.0, 1.0, 2.75, 5.0]), probs, support)
  np.testing.assert_allclose(out, [0.1, 0.2, 0.075, 0.625], atol=1e-6)


@pytest.mark.parametrize("order", ["high-first", "low-first"])
def test_distributional_critic_loss_matches_hand_computation(order):
  cfg, policy, learner, hp = _dist_setup(*((HIGH, LOW) if order == "high-first" else (LOW, HIGH)))
  critic_loss, _ = make_losses(cfg, policy)
  loss, m = critic_loss(learner.critic, learner, {}, _batch(0.5), hp, jax.random.PRNGKey(0))
  # The lower-mean target critic (LOW) gives atoms 1 + 0.5 * [-1, 0, 1] = [0.5, 1, 1.5 -> 1]:
  # 0.5 splits its 0.5 between 0 and 1, so the target is [0, 0.25, 0.75] (mean 0.75; HIGH's
  # would be [0, 0.1, 0.9]).
  target = np.array([0.0, 0.25, 0.75])
  np.testing.assert_allclose(m["target_q"], 0.75, rtol=1e-6)
  expected = -(target * np.log(HIGH)).sum() - (target * np.log(LOW)).sum()
  np.testing.assert_allclose(loss, expected, rtol=1e-6)
  np.testing.assert_allclose(m["q"], (0.3 - 0.25) / 2, rtol=1e-5)


def test_distributional_terminal_target_is_the_reward():
  cfg, policy, learner, hp = _dist_setup(HIGH, LOW)
  critic_loss, _ = make_losses(cfg, policy)
  loss, m = critic_loss(learner.critic, learner, {}, _batch(0.0), hp.replace(reward_scale=0.5),
                        jax.random.PRNGKey(0))
  # discount 0: every atom sits at 0.5 * r = 0.5, half on 0 and half on 1.
  np.testing.assert_allclose(m["target_q"], 0.5, rtol=1e-6)
  np.testing.assert_allclose(loss, -0.5 * (np.log(0.3) + np.log(0.5))
                             - 0.5 * (np.log(0.25) + np.log(0.25)), rtol=1e-6)


def test_distributional_actor_loss_is_minus_mean_expected_q():
  cfg, policy, learner, hp = _dist_setup(HIGH, LOW)
  _, actor_loss = make_losses(cfg, policy)
  loss, _ = actor_loss(learner.policy, learner, {}, _batch(0.9), hp)
  np.testing.assert_allclose(loss, -(0.3 - 0.25) / 2, rtol=1e-5)
