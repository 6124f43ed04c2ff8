"""Deeper (cascade) and wider (mixture) hyperarchies on the point task: identity start, parameter
shapes, gradients, frozen parts untouched, one compiled update, and learning a reversed heading."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hyperjax import hierarchy, networks
from hyperjax.buffer import Batch
from hyperjax.config import make_config
from hyperjax.ddpg import LearnerState, make_actor_policy, make_losses, make_update
from hyperjax.envs import make_env
from hyperjax.normalize import RunningStats, init_stats, normalize
from hyperjax.train import make_train
from hyperjax.transfer import make_hlp_policy, make_policy

OBS, ACT = 4, 2


def _random_llp(key, hidden=(16, 16)):
  actor = networks.actor_init(key, OBS, ACT, hidden, True)
  stats = RunningStats(jnp.arange(OBS, dtype=jnp.float32) * 0.1 + jax.random.uniform(key),
                       jnp.ones((OBS,)) * 2.0, jnp.float32(10.0))
  return {"actor": actor, "obs_stats": stats}


def _cfgs(modulation="hadamard", llp_hidden=(16, 16)):
  llp_cfg = make_config("smoke", env="point", actor_hidden=llp_hidden)
  cfg = make_config("smoke", env="point", actor_hidden=llp_hidden, method="hlp",
                    modulation=modulation, hyper_hidden=(8,))
  return cfg, llp_cfg


def _obs_and_stats():
  obs = jax.random.normal(jax.random.PRNGKey(2), (32, OBS)) * 3.0
  stats = RunningStats(jnp.zeros(OBS), jnp.ones(OBS) * 5.0, jnp.float32(3.0))   # HLP's own
  return obs, stats


def _llp_action(llp, obs):
  return networks.actor_apply(llp["actor"], normalize(llp["obs_stats"], obs))


def _perturb(tree, key, scale=0.3):
  leaves, treedef = jax.tree.flatten(tree)
  keys = jax.random.split(key, len(leaves))
  return treedef.unflatten([x + scale * jax.random.normal(k, x.shape)
                            for x, k in zip(leaves, keys)])


# Identity start ----------------------------------------------------------------------------------

@pytest.mark.parametrize("levels,modulation,hidden", [
    (3, "hadamard", None), (4, "hadamard", [(8,), (6, 5), (7,)]), (3, "film-pre", None)])
def test_cascade_identity_start(levels, modulation, hidden):
  cfg, llp_cfg = _cfgs(modulation)
  frozen = _random_llp(jax.random.PRNGKey(0))
  policy = hierarchy.make_cascade_policy(cfg, llp_cfg, OBS, levels, hidden=hidden)
  params = policy.init(jax.random.PRNGKey(1), frozen)
  assert set(params) == {f"level_{k}" for k in range(1, levels)}
  obs, stats = _obs_and_stats()
  np.testing.assert_array_equal(policy.apply(params, frozen, obs, stats), _llp_action(frozen, obs))


def test_two_level_cascade_is_the_hlp():
  cfg, llp_cfg = _cfgs("film")
  frozen = _random_llp(jax.random.PRNGKey(0))
  hlp = make_hlp_policy(cfg, llp_cfg, OBS)
  params = _perturb(hlp.init(jax.random.PRNGKey(1), frozen), jax.random.PRNGKey(5), 0.1)
  cascade = hierarchy.make_cascade_policy(cfg, llp_cfg, OBS, 2)
  obs, stats = _obs_and_stats()
  np.testing.assert_array_equal(cascade.apply({"level_1": params}, frozen, obs, stats),
                                hlp.apply(params, frozen, obs, stats))


def test_mixture_identity_start_is_uniform_average():
  cfg, llp_cfg = _cfgs()
  llps = [_random_llp(jax.random.PRNGKey(i)) for i in range(3)]
  policy = hierarchy.make_mixture_policy(cfg, llp_cfg, OBS, ACT, 3)
  obs, stats = _obs_and_stats()
  actions = jnp.stack([_llp_action(llp, obs) for llp in llps], axis=-2)   # (32, 3, 2)
  uniform = jnp.sum(jax.nn.softmax(jnp.zeros(3))[:, None] * actions, axis=-2)
  for frozen in ({"llps": llps}, {"llps": hierarchy.stack_llps(llps)}):   # loop and vmap paths
    params = policy.init(jax.random.PRNGKey(1), frozen)
    action = policy.apply(params, frozen, obs, stats)
    np.testing.assert_array_equal(action, uniform)
    np.testing.assert_allclose(action, actions.mean(axis=-2), atol=1e-6)
  assert float(jnp.abs(actions[:, 0] - actions[:, 1]).max()) > 0.1   # the LLPs do differ


# Parameter shapes --------------------------------------------------------------------------------

def _ln(width):
  return {"ln_bias": (width,), "ln_scale": (width,)}


def test_cascade_param_shapes_depth_3():
  cfg, llp_cfg = _cfgs("hadamard")
  hidden = [(8,), (6,)]
  want = {
      # Level 1: trunk 4 -> 8, one Hadamard head per LLP hidden layer (16 units each).
      "level_1": {"trunk": {"hidden": [{"kernel": (4, 8), "bias": (8,), **_ln(8)}]},
                  "heads": {"0": {"kernel": (8, 16), "bias": (16,)},
                            "1": {"kernel": (8, 16), "bias": (16,)}}},
      # Level 2: trunk 4 -> 6, one head for level 1's only trunk layer (8 units).
      "level_2": {"trunk": {"hidden": [{"kernel": (4, 6), "bias": (6,), **_ln(6)}]},
                  "heads": {"0": {"kernel": (6, 8), "bias": (8,)}}},
  }
  assert hierarchy.cascade_param_shapes(cfg, llp_cfg, OBS, 3, hidden) == want
  policy = hierarchy.make_cascade_policy(cfg, llp_cfg, OBS, 3, hidden)
  got = policy.init(jax.random.PRNGKey(0), _random_llp(jax.random.PRNGKey(1)))
  assert jax.tree.map(lambda x: tuple(x.shape), got) == want
  # FiLM on level 1's trunk: scale and shift; with level 1 frozen only level 2 is trained.
  film = hierarchy.cascade_param_shapes(cfg, llp_cfg, OBS, 3, hidden, variant="film",
                                        frozen_levels=1)
  assert list(film) == ["level_2"] and film["level_2"]["heads"]["0"]["kernel"] == (6, 16)


def test_mixture_param_shapes_width_3():
  cfg, llp_cfg = _cfgs("hadamard")
  policy = hierarchy.make_mixture_policy(cfg, llp_cfg, OBS, ACT, 3)
  llps = [_random_llp(jax.random.PRNGKey(i)) for i in range(3)]
  params = policy.init(jax.random.PRNGKey(0), {"llps": hierarchy.stack_llps(llps)})
  assert jax.tree.map(lambda x: tuple(x.shape), params) == {
      "trunk": {"hidden": [{"kernel": (4, 8), "bias": (8,), **_ln(8)}]},
      "heads": {"0": {"kernel": (3, 8, 16), "bias": (3, 16)},    # stacked over the 3 LLPs
                "1": {"kernel": (3, 8, 16), "bias": (3, 16)}},
      "mix": {"kernel": (8, 3), "bias": (3,)}}
  np.testing.assert_array_equal(params["mix"]["bias"], 0.0)   # equal logits
  # LLPs of different architectures: a list of per-LLP heads, LLPs looped over.
  other_cfg = make_config("smoke", env="point", actor_hidden=(12,))
  mixed = hierarchy.make_mixture_policy(cfg, [llp_cfg, other_cfg, llp_cfg], OBS, ACT, 3)
  llps[1] = _random_llp(jax.random.PRNGKey(1), hidden=(12,))
  params = mixed.init(jax.random.PRNGKey(0), {"llps": llps})
  assert [sorted(h) for h in params["heads"]] == [["0", "1"], ["0"], ["0", "1"]]
  assert params["heads"][1]["0"]["kernel"].shape == (8, 12)
  with pytest.raises(ValueError, match="one architecture"):
    mixed.init(jax.random.PRNGKey(0), {"llps": hierarchy.stack_llps([llps[0], llps[2]] * 2)})


# Gradients ---------------------------------------------------------------------------------------

def _actor_grads(cfg, policy, params, frozen):
  _, actor_loss = make_losses(cfg, policy)
  critic = networks.critic_init(jax.random.PRNGKey(3), OBS, ACT, (16,), False)
  learner = LearnerState(params, params, critic, critic, None, None, init_stats(OBS),
                         jnp.zeros((), jnp.int32))
  obs = jax.random.normal(jax.random.PRNGKey(4), (64, OBS))
  batch = Batch(obs, jnp.zeros((64, ACT)), jnp.zeros(64), obs, jnp.ones(64))
  hp = cfg.hparams()
  return jax.jit(jax.grad(lambda p: actor_loss(p, learner, frozen, batch, hp)[0]))(params)


def _head_kernel_norms(level_grads):
  heads = level_grads["heads"]
  return [float(jnp.abs(h["kernel"]).sum()) for h in heads.values()]


def test_cascade_top_level_gradient():
  cfg, llp_cfg = _cfgs()
  frozen = _random_llp(jax.random.PRNGKey(0))
  policy = hierarchy.make_cascade_policy(cfg, llp_cfg, OBS, 3)
  params = policy.init(jax.random.PRNGKey(1), frozen)
  grads = _actor_grads(cfg, policy, params, frozen)
  assert min(_head_kernel_norms(grads["level_1"])) > 0
  # At the exact identity start level 1's theta ignores its trunk (zero head kernels), so the
  # top level's gradient is exactly zero: it starts once level 1's heads have moved.
  assert max(_head_kernel_norms(grads["level_2"])) == 0.0
  moved = dict(params, level_1=_perturb(params["level_1"], jax.random.PRNGKey(6), 0.1))
  assert min(_head_kernel_norms(_actor_grads(cfg, policy, moved, frozen)["level_2"])) > 0

  # Level 1 frozen (a pretrained HLP, non-zero heads): the top level has a gradient at init.
  policy = hierarchy.make_cascade_policy(cfg, llp_cfg, OBS, 3, frozen_levels=1)
  frozen = dict(frozen, levels=[{"params": moved["level_1"], "obs_stats": init_stats(OBS)}])
  params = policy.init(jax.random.PRNGKey(1), frozen)
  grads = _actor_grads(cfg, policy, params, frozen)
  assert set(grads) == {"level_2"}
  assert min(_head_kernel_norms(grads["level_2"])) > 0


def test_mixture_gradient_reaches_every_head():
  cfg, llp_cfg = _cfgs()
  policy = hierarchy.make_mixture_policy(cfg, llp_cfg, OBS, ACT, 3)
  frozen = {"llps": hierarchy.stack_llps([_random_llp(jax.random.PRNGKey(i)) for i in range(3)])}
  grads = _actor_grads(cfg, policy, policy.init(jax.random.PRNGKey(1), frozen), frozen)
  for head in grads["heads"].values():
    assert np.all(np.abs(np.asarray(head["kernel"])).sum(axis=(1, 2)) > 0)   # every LLP's head
  assert float(jnp.abs(grads["mix"]["kernel"]).sum()) > 0
  assert set(grads) == {"trunk", "heads", "mix"}


# One compiled update; frozen parts untouched -----------------------------------------------------

def _cascade_frozen_level_1():
  cfg, llp_cfg = _cfgs()
  lower = hierarchy.make_cascade_policy(cfg, llp_cfg, OBS, 2)
  level_1 = _perturb(lower.init(jax.random.PRNGKey(8), {})["level_1"], jax.random.PRNGKey(9), 0.1)
  def frozen_of(seed):
    return dict(_random_llp(jax.random.PRNGKey(seed)),
                levels=[{"params": _perturb(level_1, jax.random.PRNGKey(seed), 0.01),
                         "obs_stats": init_stats(OBS)}])
  policy = hierarchy.make_cascade_policy(cfg, llp_cfg, OBS, 3, frozen_levels=1)
  return cfg, policy, frozen_of, {"level_2"}


def _mixture_stacked():
  cfg, llp_cfg = _cfgs()
  def frozen_of(seed):
    return {"llps": hierarchy.stack_llps([_random_llp(jax.random.PRNGKey(seed + i))
                                          for i in range(3)])}
  policy = hierarchy.make_mixture_policy(cfg, llp_cfg, OBS, ACT, 3)
  return cfg, policy, frozen_of, {"trunk", "heads", "mix"}


@pytest.mark.parametrize("setup", [_cascade_frozen_level_1, _mixture_stacked])
def test_update_compiles_once_and_keeps_frozen_parts(setup):
  cfg, policy, frozen_of, trainable = setup()
  init_learner, update = make_update(cfg, policy)
  frozen_a, frozen_b = frozen_of(0), frozen_of(10)
  copies = [jax.tree.map(np.array, f) for f in (frozen_a, frozen_b)]
  critic = networks.critic_init(jax.random.PRNGKey(3), OBS, ACT, cfg.critic_hidden,
                                cfg.layer_norm)
  learner = init_learner(jax.random.PRNGKey(1), frozen_a, critic)
  key_obs, key_action, key_reward = jax.random.split(jax.random.PRNGKey(4), 3)
  obs = jax.random.normal(key_obs, (64, OBS))
  batch = Batch(obs, jax.random.uniform(key_action, (64, ACT), minval=-1.0, maxval=1.0),
                jax.random.normal(key_reward, (64,)), obs[::-1], jnp.full((64,), 0.97))
  step = jax.jit(update)
  start = jax.tree.map(np.array, learner.policy)
  hp_b = dataclasses.replace(cfg, actor_lr=1e-2, tau=0.5, gamma=0.9).hparams()
  # Actor steps at the 1st and 3rd update (policy_delay=2); the trunks get a gradient from the
  # 3rd, once the zero head kernels have moved.
  for i, (frozen, hp) in enumerate([(frozen_a, cfg.hparams()), (frozen_b, hp_b),
                                    (frozen_a, hp_b)]):
    learner, _ = step(learner, frozen, batch, hp, jax.random.PRNGKey(5 + i))
  assert step._cache_size() == 1   # traced hyperparameters and frozen values: one program
  assert set(learner.policy) == trainable
  changed = jax.tree.map(lambda a, b: bool(np.any(np.asarray(a) != b)), learner.policy, start)
  assert all(jax.tree.leaves(changed)), changed   # every trainable leaf took a step
  for frozen, copy in zip((frozen_a, frozen_b), copies):
    jax.tree.map(np.testing.assert_array_equal, frozen, copy)


# Learning on the point task ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def point_transfer():
  """Two LLPs (seeds 0, 1) pretrained on the source task as one program; the direction opposite
  to LLP 0's heading; the zero-shot return of each LLP there."""
  llp_cfg = make_config("smoke", env="point", steps=12_800)
  env = make_env("point", None, llp_cfg.episode_length)
  trainer = make_train(llp_cfg, env, make_actor_policy(OBS, ACT, llp_cfg.actor_hidden,
                                                       llp_cfg.layer_norm))
  keys = jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)])
  state, metrics = jax.jit(jax.vmap(trainer.train, in_axes=(0, None, None)))(
      keys, llp_cfg.hparams(), {})
  assert np.all(np.asarray(metrics["final"]["eval_return"]) > 150)   # both run somewhere
  llps = jax.device_get({"actor": state.learner.policy, "obs_stats": state.learner.obs_stats})
  llp_0 = jax.tree.map(lambda x: x[0], llps)
  heading = _heading(env, llp_0)
  opposite = str(float(np.degrees(np.arctan2(-heading[1], -heading[0]))))

  zs_cfg = make_config("smoke", env="point", method="zeroshot", direction=opposite)
  zs_trainer = make_train(zs_cfg, env, make_policy(zs_cfg, llp_cfg, OBS, ACT))
  hp, key = zs_cfg.hparams(), jax.random.PRNGKey(7)
  zs = jax.jit(jax.vmap(lambda f: zs_trainer.evaluate(zs_trainer.init(key, hp, f), hp, f)))(llps)
  return dict(llp_cfg=llp_cfg, env=env, llps=llps, llp_0=llp_0, opposite=opposite, key=key,
              zs_return=np.asarray(zs["eval_return"]))


def _heading(env, llp):
  """Unit velocity of the LLP after 50 steps from a reset (one scanned rollout)."""
  def body(state, _):
    return env.step(state, _llp_action(llp, state.obs)), None
  state, _ = jax.jit(lambda key: jax.lax.scan(body, env.reset(key), None, length=50))(
      jax.random.PRNGKey(0))
  v = np.asarray(state.pipeline_state[2:])
  return v / (np.linalg.norm(v) + 1e-9)


def _transfer(point_transfer, make_policy_fn, frozen, **overrides):
  cfg = make_config("smoke", env="point", method="hlp", steps=9_600,
                    direction=point_transfer["opposite"], **overrides)
  trainer = make_train(cfg, point_transfer["env"], make_policy_fn(cfg))
  copy = jax.tree.map(np.array, frozen)
  state, metrics = jax.jit(trainer.train)(point_transfer["key"], cfg.hparams(), frozen)
  jax.tree.map(np.testing.assert_array_equal, frozen, copy)   # frozen parts bitwise unchanged
  assert bool(np.all(metrics["chunks"]["finite"]))
  return state, metrics


def test_cascade_depth_3_learns_the_reversed_heading(point_transfer):
  llp_cfg, zs_return = point_transfer["llp_cfg"], point_transfer["zs_return"][0]
  state, metrics = _transfer(
      point_transfer, lambda cfg: hierarchy.make_cascade_policy(cfg, llp_cfg, OBS, 3),
      point_transfer["llp_0"])
  jump = float(metrics["chunks"]["eval_return"][0])
  final = float(metrics["final"]["eval_return"])
  np.testing.assert_allclose(jump, zs_return, rtol=1e-4, atol=1e-3)   # identity start
  assert final > zs_return + 150, (zs_return, metrics["chunks"]["eval_return"], final)
  assert set(state.learner.policy) == {"level_1", "level_2"}   # the LLP is not trained
  assert min(_head_kernel_norms(state.learner.policy["level_2"])) > 0   # the top level learned


def test_mixture_width_2_learns_the_reversed_heading(point_transfer):
  llp_cfg, zs_return = point_transfer["llp_cfg"], point_transfer["zs_return"]
  state, metrics = _transfer(
      point_transfer, lambda cfg: hierarchy.make_mixture_policy(cfg, llp_cfg, OBS, ACT, 2),
      {"llps": point_transfer["llps"]})
  final = float(metrics["final"]["eval_return"])
  assert final > zs_return[0] + 150, (zs_return, metrics["chunks"]["eval_return"], final)
  assert set(state.learner.policy) == {"trunk", "heads", "mix"}
  assert float(jnp.abs(state.learner.policy["mix"]["kernel"]).sum()) > 0   # weights depend on s


@pytest.mark.parametrize("modulation", ["film", "film-pre", "bias", "lora", "full"])
def test_modulation_variant_learns_the_reversed_heading(point_transfer, modulation):
  """The paper's Hadamard HLP is tested in test_transfer.py; every other variant, the same way."""
  llp_cfg, zs_return = point_transfer["llp_cfg"], point_transfer["zs_return"][0]
  state, metrics = _transfer(point_transfer, lambda cfg: make_policy(cfg, llp_cfg, OBS, ACT),
                             point_transfer["llp_0"], modulation=modulation)
  jump = float(metrics["chunks"]["eval_return"][0])
  final = float(metrics["final"]["eval_return"])
  np.testing.assert_allclose(jump, zs_return, rtol=1e-4, atol=1e-3)   # identity start
  assert final > zs_return + 150, (modulation, zs_return, metrics["chunks"]["eval_return"], final)
  assert set(state.learner.policy) == {"trunk", "heads"}   # the LLP is not trained
