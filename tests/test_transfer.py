"""Hyperarchical transfer on the point task: identity start for every modulation variant, frozen
LLP bitwise unchanged with non-zero HLP gradients, and an HLP that learns a target direction."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hyperjax import networks
from hyperjax.config import make_config
from hyperjax.ddpg import make_actor_policy, make_losses
from hyperjax.envs import make_env
from hyperjax.modulation import MODULATIONS
from hyperjax.normalize import RunningStats, init_stats
from hyperjax.runner import stack_hparams
from hyperjax.train import make_train
from hyperjax.transfer import make_policy


def _random_llp(key, obs_size=4, action_size=2, hidden=(16, 16), layer_norm=True):
  actor = networks.actor_init(key, obs_size, action_size, hidden, layer_norm)
  stats = RunningStats(jnp.arange(obs_size, dtype=jnp.float32) * 0.1,
                       jnp.ones((obs_size,)) * 2.0, jnp.float32(10.0))
  return {"actor": actor, "obs_stats": stats}


def _cfgs(modulation="hadamard", layer_norm=True, **kw):
  llp_cfg = make_config("smoke", env="point", actor_hidden=(16, 16), layer_norm=layer_norm)
  cfg = make_config("smoke", env="point", actor_hidden=(16, 16), layer_norm=layer_norm,
                    method="hlp", modulation=modulation, hyper_hidden=(8,), **kw)
  return cfg, llp_cfg


@pytest.mark.parametrize("modulation", MODULATIONS)
@pytest.mark.parametrize("layer_norm", [True, False])
def test_identity_start(modulation, layer_norm):
  cfg, llp_cfg = _cfgs(modulation, layer_norm)
  frozen = _random_llp(jax.random.PRNGKey(0), layer_norm=layer_norm)
  policy = make_policy(cfg, llp_cfg, 4, 2)
  params = policy.init(jax.random.PRNGKey(1), frozen)
  obs = jax.random.normal(jax.random.PRNGKey(2), (32, 4)) * 3.0
  stats = RunningStats(jnp.zeros(4), jnp.ones(4) * 5.0, jnp.float32(3.0))   # HLP's own stats
  hlp_action = policy.apply(params, frozen, obs, stats)
  from hyperjax.normalize import normalize
  llp_action = networks.actor_apply(frozen["actor"], normalize(frozen["obs_stats"], obs))
  np.testing.assert_array_equal(hlp_action, llp_action)


def test_film_pre_acts_between_layer_norm_and_relu_and_film_after_relu():
  """One layer by hand: z = x W + b = (2, -1, 0.5, -2), LN(z) with unit scale and zero bias,
  then gamma = (1, 0, -0.5, 0) and beta = (0, 1, 0, -0.5). film-pre: relu(LN(z) (1 + gamma) +
  beta); film: relu(LN(z)) (1 + gamma) + beta, whose shift gives the next layer a negative input."""
  from hyperjax.modulation import get_modulation
  x = jnp.array([[1.0, 0.0]])
  kernel = jnp.array([[2.0, -1.0, 0.5, -2.0], [0.0, 0.0, 0.0, 0.0]])
  layer = {"kernel": kernel, "bias": jnp.zeros(4), "ln_scale": jnp.ones(4), "ln_bias": jnp.zeros(4)}
  act = networks._activation(layer)   # pylint: disable=protected-access
  theta = jnp.array([[1.0, 0.0, -0.5, 0.0, 0.0, 1.0, 0.0, -0.5]])
  z = np.array([2.0, -1.0, 0.5, -2.0])
  ln = (z - z.mean()) / np.sqrt(z.var() + 1e-5)   # mean -0.125, var 2.296875
  pre = np.maximum(ln * np.array([2.0, 1.0, 0.5, 1.0]) + np.array([0.0, 1.0, 0.0, -0.5]), 0.0)
  post = np.maximum(ln, 0.0) * np.array([2.0, 1.0, 0.5, 1.0]) + np.array([0.0, 1.0, 0.0, -0.5])
  got_pre = get_modulation("film-pre")(x, kernel, layer["bias"], act, theta, 2, 4)
  got_post = get_modulation("film")(x, kernel, layer["bias"], act, theta, 2, 4)
  np.testing.assert_allclose(got_pre[0], pre, rtol=1e-5)
  np.testing.assert_allclose(got_post[0], post, rtol=1e-5)
  assert got_pre.min() >= 0.0 and got_post[0, 3] == pytest.approx(-0.5)
  # ln = (1.4021, -0.5773, 0.4124, -1.2372): film-pre's second unit is relu(-0.5773 + 1).
  assert got_pre[0, 1] == pytest.approx(1.0 - 0.5773, abs=1e-4)


def test_modulating_one_layer_only():
  cfg, llp_cfg = _cfgs("film", modulate_layers=(1,))
  frozen = _random_llp(jax.random.PRNGKey(0))
  params = make_policy(cfg, llp_cfg, 4, 2).init(jax.random.PRNGKey(1), frozen)
  assert list(params["heads"]) == ["1"]
  assert params["heads"]["1"]["kernel"].shape == (8, 2 * 16)   # FiLM: scale and shift


def test_hlp_gradient_flows_through_frozen_llp():
  cfg, llp_cfg = _cfgs()
  frozen = _random_llp(jax.random.PRNGKey(0))
  policy = make_policy(cfg, llp_cfg, 4, 2)
  params = policy.init(jax.random.PRNGKey(1), frozen)
  _, actor_loss = make_losses(cfg, policy)
  critic = networks.critic_init(jax.random.PRNGKey(3), 4, 2, (16,), False)
  from hyperjax.buffer import Batch
  from hyperjax.ddpg import LearnerState
  learner = LearnerState(params, params, critic, critic, None, None, init_stats(4),
                         jnp.zeros((), jnp.int32))
  obs = jax.random.normal(jax.random.PRNGKey(4), (64, 4))
  batch = Batch(obs, jnp.zeros((64, 2)), jnp.zeros(64), obs, jnp.ones(64))
  grads = jax.grad(lambda p: actor_loss(p, learner, frozen, batch, cfg.hparams())[0])(params)
  # The heads start at zero, so a non-zero head gradient can only come through the LLP.
  for head in grads["heads"].values():
    assert float(jnp.abs(head["kernel"]).sum()) > 0
  assert set(grads) == {"trunk", "heads"}   # no LLP parameter is a trainable leaf


@pytest.fixture(scope="module")
def pretrained_llp(long_run_jit):
  cfg = make_config("smoke", env="point", steps=44_800)
  env = make_env("point", None, cfg.episode_length)
  policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                             cfg.layer_norm)
  trainer = make_train(cfg, env, policy)
  state, metrics = long_run_jit(trainer.train)(jax.random.PRNGKey(0), cfg.hparams(), {})
  frozen = {"actor": state.learner.policy, "obs_stats": state.learner.obs_stats}
  assert float(metrics["final"]["eval_return"]) > 250   # it learned to run somewhere
  return cfg, jax.device_get(frozen)


@pytest.mark.parametrize("method", ["hlp", "finetune"])
def test_actor_anchor_is_the_frozen_llps_action_where_the_policy_starts(method):
  # The behaviour action of actor_anchor is the LLP's own, which both methods start from: at
  # init the anchor term and its gradient are zero; a moved policy is pulled back.
  cfg, llp_cfg = _cfgs(actor_anchor=1.0)
  cfg = dataclasses.replace(cfg, method=method)
  frozen = _random_llp(jax.random.PRNGKey(3))
  policy = make_policy(cfg, llp_cfg, 4, 2)
  params, stats = policy.init(jax.random.PRNGKey(4), frozen), policy.init_obs_stats(frozen)
  obs = jax.random.normal(jax.random.PRNGKey(5), (6, 4))
  np.testing.assert_allclose(policy.anchor(frozen, obs), policy.apply(params, frozen, obs, stats),
                             atol=1e-6)
  distance = lambda p: jnp.mean(jnp.square(policy.apply(p, frozen, obs, stats)
                                           - policy.anchor(frozen, obs)))
  moved = jax.tree.map(lambda x: x + 0.3, params)
  assert float(distance(moved)) > 1e-3
  grads = jax.grad(distance)(moved)
  stepped = jax.tree.map(lambda p, g: p - 0.05 * g, moved, grads)
  assert float(distance(stepped)) < float(distance(moved))


def test_hlp_learns_target_directions_above_zeroshot(pretrained_llp, long_run_jit):
  llp_cfg, frozen = pretrained_llp
  base = dict(env="point", steps=32_000, actor_hidden=llp_cfg.actor_hidden,
              layer_norm=llp_cfg.layer_norm, obs_norm=llp_cfg.obs_norm)
  cfg = make_config("smoke", method="hlp", **base)
  zs_cfg = make_config("smoke", method="zeroshot", **base)
  env = make_env("point", None, cfg.episode_length)

  # Where does the LLP run? Target +x (the paper's kind of task) and the opposite of its heading.
  zs_trainer = make_train(zs_cfg, env, make_policy(zs_cfg, llp_cfg, 4, 2))
  heading = _heading(env, frozen)
  opposite = float(np.degrees(np.arctan2(-heading[1], -heading[0])))
  directions = ["+x", str(opposite)]
  hps = stack_hparams([dataclasses.replace(cfg, direction=d).hparams() for d in directions])
  keys = jnp.stack([jax.random.PRNGKey(7)] * 2)
  frozen_copy = jax.tree.map(np.array, frozen)

  zs = jax.jit(jax.vmap(lambda k, h: zs_trainer.evaluate(zs_trainer.init(k, h, frozen), h,
                                                          frozen)))(keys, hps)
  policy = make_policy(cfg, llp_cfg, 4, 2)
  trainer = make_train(cfg, env, policy)
  state, metrics = long_run_jit(jax.vmap(trainer.train, in_axes=(0, 0, None)))(keys, hps,
                                                                               frozen)

  zs_ret, hlp_ret = np.asarray(zs["eval_return"]), np.asarray(metrics["final"]["eval_return"])
  jump = np.asarray(metrics["chunks"]["eval_return"][:, 0])
  np.testing.assert_allclose(jump, zs_ret, rtol=1e-4, atol=1e-3)   # identity start = zero-shot
  assert hlp_ret[1] > zs_ret[1] + 200, (zs_ret, hlp_ret)   # reverses the LLP's heading
  assert hlp_ret[0] > max(zs_ret[0], 0.0) + 10.0 or hlp_ret[0] > 300, (zs_ret, hlp_ret)
  # The frozen LLP is bitwise unchanged and is not part of the trained state.
  jax.tree.map(np.testing.assert_array_equal, frozen, frozen_copy)
  assert set(state.learner.policy) == {"trunk", "heads"}


def _heading(env, frozen):
  from hyperjax.normalize import normalize
  state = jax.jit(env.reset)(jax.random.PRNGKey(0))
  step = jax.jit(env.step)
  act = jax.jit(lambda obs: networks.actor_apply(frozen["actor"],
                                                 normalize(frozen["obs_stats"], obs)))
  for _ in range(50):
    state = step(state, act(state.obs))
  v = np.asarray(state.pipeline_state[2:])
  return v / (np.linalg.norm(v) + 1e-9)


def test_staggered_eval_of_the_hlp_acts_through_the_frozen_llp(pretrained_llp):
  """Two groups of eval envs (chunks of half an episode): each group's HLP snapshot modulates
  the frozen LLP. The first eval row (chunk 1's: the identity-start HLP) is the zero-shot LLP's
  return, the second scores the HLP after one chunk of learning, and the LLP stays bitwise."""
  llp_cfg, frozen = pretrained_llp
  base = dict(env="point", steps=8_000, eval_every=1_600, actor_hidden=llp_cfg.actor_hidden,
              layer_norm=llp_cfg.layer_norm, obs_norm=llp_cfg.obs_norm, direction="-x")
  cfg = make_config("smoke", method="hlp", **base)
  assert cfg.eval_groups == 2
  zs_cfg = make_config("smoke", method="zeroshot", **base)
  env = make_env("point", None, cfg.episode_length)
  zs_trainer = make_train(zs_cfg, env, make_policy(zs_cfg, llp_cfg, 4, 2))
  key, hp = jax.random.PRNGKey(3), cfg.hparams()
  frozen_copy = jax.tree.map(np.array, frozen)
  zs = jax.jit(lambda k: zs_trainer.evaluate(zs_trainer.init(k, hp, frozen), hp, frozen))(key)
  trainer = make_train(cfg, env, make_policy(cfg, llp_cfg, 4, 2))
  _, metrics = jax.jit(trainer.train)(key, hp, frozen)
  chunks = jax.device_get(metrics["chunks"])
  assert chunks["eval_valid"].tolist() == [False, True, True]
  np.testing.assert_allclose(chunks["eval_return"][1], zs["eval_return"], rtol=1e-4, atol=1e-3)
  assert abs(float(chunks["eval_return"][2]) - float(zs["eval_return"])) > 1e-2
  jax.tree.map(np.testing.assert_array_equal, frozen, frozen_copy)
