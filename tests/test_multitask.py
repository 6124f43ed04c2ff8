"""Several source tasks: a task drawn per env and per episode (``task_set``), the task's direction
in the observation (``observe_task``), the eval envs' fixed tasks, and pretrain -> transfer through
the command line."""

import json
import os
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hyperjax import cli
from hyperjax.config import Config, make_config
from hyperjax.envs import EpisodeAutoReset, make_env, task_velocity
from hyperjax.envs.point import PointMass
from hyperjax.envs.tasks import AXIS_TASKS

NUM_ENVS, EPISODE_LENGTH, NUM_STEPS = 64, 4, 13   # three auto-resets per env
POINT = ("--preset", "smoke", "--env", "point", "--quiet")


def rollout(env, seed=0):
  """``NUM_STEPS`` steps of ``NUM_ENVS`` envs with random actions, one jitted scan: the reset
  state and the stacked states after each step."""

  @jax.jit
  def run(key):
    key_reset, key_actions = jax.random.split(key)
    state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key_reset, NUM_ENVS),
                                                  jnp.asarray([1.0, 0.0, 0.0]))
    actions = jax.random.uniform(key_actions, (NUM_STEPS, NUM_ENVS, env.action_size),
                                 minval=-1.0, maxval=1.0)

    def body(state, action):
      state = jax.vmap(env.step)(state, action)
      return state, state

    _, states = jax.lax.scan(body, state, actions)
    return state, states

  return jax.device_get(run(jax.random.PRNGKey(seed)))


@pytest.fixture(scope="module")
def directions():
  """A "directions" rollout of the point mass observing its task."""
  return rollout(make_env("point", episode_length=EPISODE_LENGTH, task_set="directions",
                          observe_task=True))


def _episode_tasks(first, states):
  """(steps + 1, envs, 3): the task the policy acts under before each step (the reset's first)."""
  return np.concatenate([first.info["task"][None], states.info["task"]])


def test_default_make_env_is_unchanged():
  env = make_env("point")
  assert type(env) is EpisodeAutoReset and type(env.env) is PointMass
  assert env.observation_size == 4
  state = env.reset(jax.random.PRNGKey(0))
  assert "first_task" not in state.info and "task_key" not in state.info
  np.testing.assert_array_equal(state.info["task"], [1.0, 0.0, 0.0])
  assert make_env("point", observe_task=True).observation_size == 6


def test_directions_are_unit_vectors_redrawn_per_env_and_episode(directions):
  first, states = directions
  tasks = _episode_tasks(first, states)
  np.testing.assert_array_equal(tasks[..., 0], 0.0)                  # no speed term
  np.testing.assert_allclose(np.linalg.norm(tasks[..., 1:], axis=-1), 1.0, atol=1e-6)
  assert len(np.unique(tasks[0, :, 1])) == NUM_ENVS                  # differ across envs
  done = states.done > 0
  assert done.sum(axis=0).min() == NUM_STEPS // EPISODE_LENGTH       # every env auto-reset
  changed = np.any(tasks[1:] != tasks[:-1], axis=-1)
  np.testing.assert_array_equal(changed, done)                      # redrawn exactly at resets
  angles = np.degrees(np.arctan2(tasks[..., 2], tasks[..., 1])) % 360.0
  assert np.histogram(angles, bins=4, range=(0, 360))[0].min() > 0.15 * angles.size
  np.testing.assert_array_equal(first.info["first_task"], tasks[0])
  np.testing.assert_array_equal(states.info["first_task"][-1], tasks[0])   # kept for the evals


def test_the_reward_uses_the_task_of_its_episode(directions):
  first, states = directions
  tasks = _episode_tasks(first, states)
  velocity = states.info["final_obs"][..., :2]   # v' before any reset: the point's obs starts so
  np.testing.assert_allclose(states.metrics["task_velocity"],
                             task_velocity(tasks[:-1], velocity), rtol=1e-5, atol=1e-6)


def test_axes_gives_only_the_four_axis_directions():
  first, states = rollout(make_env("point", episode_length=EPISODE_LENGTH, task_set="axes"))
  tasks = _episode_tasks(first, states).reshape(-1, 3)
  rows = {tuple(t) for t in tasks}
  assert rows == {tuple(t) for t in AXIS_TASKS}
  counts = [(tasks == t).all(axis=-1).sum() for t in AXIS_TASKS]
  assert min(counts) > 0.15 * len(tasks)


def test_observe_task_appends_the_task_new_after_reset_old_in_final_obs(directions):
  first, states = directions
  tasks = _episode_tasks(first, states)
  obs = np.concatenate([first.obs[None], states.obs])
  assert obs.shape[-1] == 6
  np.testing.assert_array_equal(obs[..., 4:], tasks[..., 1:])     # obs: the task acted under next
  np.testing.assert_array_equal(states.info["final_obs"][..., 4:], tasks[:-1, :, 1:])   # s': old
  done = states.done > 0
  assert np.any(states.obs[done][:, 4:] != states.info["final_obs"][done][:, 4:])
  # The rest is the plain env's observation: the same keys draw the same tasks and states.
  plain_first, plain = rollout(make_env("point", episode_length=EPISODE_LENGTH,
                                        task_set="directions"))
  np.testing.assert_array_equal(states.obs[..., :4], plain.obs)
  np.testing.assert_array_equal(states.info["final_obs"][..., :4], plain.info["final_obs"])
  np.testing.assert_array_equal(states.info["task"], plain.info["task"])
  np.testing.assert_array_equal(first.info["first_obs"][..., 4:], first.info["task"][..., 1:])


def test_observe_task_with_a_fixed_task():
  for direction, tail in ((None, [0.0, 0.0]), ("+y", [0.0, 1.0])):
    env = make_env("point", direction=direction, episode_length=2, observe_task=True)
    state = env.reset(jax.random.PRNGKey(1))
    for _ in range(3):   # through an auto-reset
      np.testing.assert_array_equal(state.obs[4:], tail)
      state = env.step(state, jnp.ones(2))


def test_ant_observation_size_with_observe_task():
  with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    assert make_env("ant", observe_task=True, task_set="axes").observation_size == 27 + 2


def test_eval_envs_score_every_eval_point_on_their_first_task():
  """``train.evaluate`` from a state whose envs have moved on (new episodes, new tasks) gives the
  same metrics as from the initial state: eval envs go back to their first states and tasks."""
  from hyperjax.ddpg import make_actor_policy
  from hyperjax.train import make_train
  cfg = make_config("smoke", env="point", task_set="directions", observe_task=True)
  env = make_env("point", None, cfg.episode_length, task_set="directions", observe_task=True)
  policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                             cfg.layer_norm)
  trainer = make_train(cfg, env, policy)
  hp = cfg.hparams()
  state = jax.jit(trainer.init)(jax.random.PRNGKey(0), hp, {})

  @jax.jit
  def advance(env_state):
    def body(env_state, key):
      action = jax.random.uniform(key, (cfg.num_envs + cfg.num_eval_envs, 2), minval=-1, maxval=1)
      return jax.vmap(env.step)(env_state, action), None
    return jax.lax.scan(body, env_state, jax.random.split(jax.random.PRNGKey(1),
                                                          cfg.episode_length + 7))[0]

  moved = state.replace(env_state=advance(state.env_state))
  eval_tasks = slice(cfg.num_envs, None)
  assert np.any(moved.env_state.info["task"][eval_tasks] != state.env_state.info["task"][eval_tasks])
  evaluate = jax.jit(trainer.evaluate)
  before, after = jax.device_get((evaluate(state, hp, {}), evaluate(moved, hp, {})))
  for name in before:
    np.testing.assert_array_equal(after[name], before[name], err_msg=name)


def test_config_validation():
  cfg = make_config("smoke")
  assert cfg.task_set == "any" and cfg.observe_task is False
  with pytest.raises(ValueError, match=r"unknown task_set 'circle': expected one of any, "
                     r"directions, axes"):
    make_config("smoke", task_set="circle")
  with pytest.raises(ValueError, match="task_set 'axes' draws the pretraining tasks"):
    make_config("smoke", task_set="axes", direction="+x")
  with pytest.raises(ValueError, match="unknown task_set"):
    make_env("point", task_set="circle")
  with pytest.raises(ValueError, match="fixes one"):
    make_env("point", direction="-y", task_set="directions")
  old = {k: v for k, v in cfg.to_dict().items() if k not in ("task_set", "observe_task")}
  assert Config.from_dict(old) == cfg   # run directories from before these fields still load


def test_help_lists_the_new_options(capsys):
  with pytest.raises(SystemExit):
    cli.main(["pretrain", "--help"])
  text = capsys.readouterr().out
  assert "--task-set" in text and "--observe-task" in text


def test_pretrain_on_directions_then_transfer_inherits_observe_task(tmp_path, capsys):
  llp = str(tmp_path / "p")
  assert cli.main(["pretrain", *POINT, "--steps", "6400", "--task-set", "directions",
                   "--observe-task", "true", "--out", llp]) == 0
  with open(os.path.join(llp, "config.json")) as f:
    cfg = Config.from_dict(json.load(f)["config"])
  assert cfg.task_set == "directions" and cfg.observe_task is True and cfg.direction is None
  with open(os.path.join(llp, "metrics.csv")) as f:
    rows = f.read().splitlines()[1:]
  assert rows and all(r.startswith("pretrain,directions,0,") for r in rows)

  # Transfer: the target env observes the target direction (the LLP's input size fits), and its
  # tasks are fixed directions whatever the LLP's task set.
  out = str(tmp_path / "t")
  assert cli.main(["transfer", *POINT, "--llp", llp, "--dir", "+x", "--method", "zeroshot",
                   "--out", out]) == 0
  with open(os.path.join(out, "config.json")) as f:
    meta = json.load(f)
  zeroshot = Config.from_dict(meta["configs"]["zeroshot"])
  assert zeroshot.observe_task is True and zeroshot.task_set == "any"
  assert zeroshot.direction == "+x"
  capsys.readouterr()
  assert cli.main(["transfer", *POINT, "--llp", llp, "--dir", "+x", "--method", "zeroshot",
                   "--observe-task", "false", "--out", str(tmp_path / "t2")]) == 2
  assert "observe_task must match the LLP's" in capsys.readouterr().err
  assert cli.main(["transfer", *POINT, "--llp", llp, "--dir", "+x", "--method", "zeroshot",
                   "--task-set", "axes", "--out", str(tmp_path / "t3")]) == 2
  assert "fixes one" in capsys.readouterr().err
  assert not os.path.exists(tmp_path / "t2") and not os.path.exists(tmp_path / "t3")
