"""The point-mass task: reward semantics per task, termination vs truncation, one compiled step."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hyperjax.envs import make_env, task_vector

DIRECTIONS = [None, "+x", "-x", "+y", "-y", 45]
V = np.array([3.0, 4.0], np.float32)  # the velocity held over the step: speed 5


def _hold_action(env, v):
  """The action that keeps velocity v over one step: max_accel * a = damping * v."""
  point = env.unwrapped
  return jnp.asarray(point._damping * v / point._max_accel, jnp.float32)


def _with_velocity(state, v, p=(0.0, 0.0)):
  x = jnp.asarray(np.concatenate([p, v]), jnp.float32)
  return state.replace(pipeline_state=x)


def _expected_task_term(direction, v):
  if direction is None:
    return float(np.linalg.norm(v))
  return float(task_vector(direction)[1:] @ v)


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_reward_is_the_task_velocity_for_a_known_velocity(direction):
  env = make_env("point", direction=direction)
  state = _with_velocity(env.reset(jax.random.PRNGKey(0)), V)
  action = _hold_action(env, V)
  ctrl_cost = env.unwrapped._ctrl_cost_weight * float(jnp.sum(action ** 2))
  next_state = env.step(state, action)
  np.testing.assert_allclose(next_state.pipeline_state[2:], V, rtol=1e-6)
  np.testing.assert_allclose(next_state.pipeline_state[:2], 0.1 * V, rtol=1e-6)
  expected = {None: 5.0, "+x": 3.0, "-x": -3.0, "+y": 4.0, "-y": -4.0, 45: 7.0 / math.sqrt(2)}
  assert _expected_task_term(direction, V) == pytest.approx(expected[direction])
  assert float(next_state.metrics["task_velocity"]) == pytest.approx(expected[direction], rel=1e-5)
  assert float(next_state.reward) == pytest.approx(expected[direction] - ctrl_cost, rel=1e-5)
  assert float(next_state.metrics["speed"]) == pytest.approx(5.0, rel=1e-5)
  assert float(next_state.metrics["x_position"]) == pytest.approx(0.3, rel=1e-5)
  assert float(next_state.metrics["y_position"]) == pytest.approx(0.4, rel=1e-5)


def test_reset_task_argument_overrides_the_default():
  env = make_env("point", direction="+x")
  state = env.reset(jax.random.PRNGKey(0), jnp.asarray(task_vector("-y")))
  np.testing.assert_array_equal(state.info["task"], [0.0, 0.0, -1.0])
  next_state = env.step(_with_velocity(state, V), _hold_action(env, V))
  assert float(next_state.metrics["task_velocity"]) == pytest.approx(-4.0, rel=1e-5)


def test_leaving_the_arena_terminates_and_resets():
  env = make_env("point", arena=1.0, episode_length=100)
  first = env.reset(jax.random.PRNGKey(1))
  state = _with_velocity(first, np.array([2.0, 0.0], np.float32), p=(0.95, 0.0))
  action = _hold_action(env, np.array([2.0, 0.0], np.float32))
  next_state = env.step(state, action)
  assert float(next_state.info["terminated"]) == 1.0
  assert float(next_state.info["truncation"]) == 0.0
  assert float(next_state.done) == 1.0
  assert int(next_state.info["steps"]) == 0
  # The transition's s' is outside the arena; the next observation is the reset one.
  assert float(next_state.info["final_obs"][2]) == pytest.approx(1.15, rel=1e-5)
  np.testing.assert_array_equal(next_state.obs, first.obs)
  np.testing.assert_array_equal(next_state.pipeline_state, first.pipeline_state)
  # Inside the arena nothing ends.
  inside = env.step(_with_velocity(first, np.zeros(2, np.float32)), jnp.zeros(2))
  assert float(inside.done) == 0.0 and float(inside.info["terminated"]) == 0.0


def test_time_limit_truncates_with_the_true_final_obs():
  env = make_env("point", episode_length=3)
  first = env.reset(jax.random.PRNGKey(2))
  action = jnp.array([1.0, -0.5])
  state = first
  for t in range(1, 3):
    state = env.step(state, action)
    assert float(state.done) == 0.0 and int(state.info["steps"]) == t
    np.testing.assert_array_equal(state.info["final_obs"], state.obs)
  before = state
  state = env.step(before, action)
  assert float(state.info["truncation"]) == 1.0
  assert float(state.info["terminated"]) == 0.0
  assert float(state.done) == 1.0
  expected_final = env.unwrapped.step(before, action).obs  # the step without the time limit
  np.testing.assert_allclose(state.info["final_obs"], expected_final, rtol=1e-6)
  assert not np.allclose(state.info["final_obs"], first.obs)
  np.testing.assert_array_equal(state.obs, first.obs)
  assert int(state.info["steps"]) == 0
  # The reward of the truncated step is that of the real transition.
  assert float(state.reward) == pytest.approx(float(env.unwrapped.step(before, action).reward))


def test_one_compiled_step_serves_every_direction():
  env = make_env("point", episode_length=50)
  traces = {"reset": 0, "step": 0}

  def reset_fn(key, task):
    traces["reset"] += 1
    return env.reset(key, task)

  def step_fn(state, action):
    traces["step"] += 1
    return env.step(state, action)

  reset = jax.jit(jax.vmap(reset_fn))
  step = jax.jit(jax.vmap(step_fn))
  n = len(DIRECTIONS)
  action = jnp.tile(_hold_action(env, V), (n, 1))
  for directions in (DIRECTIONS, DIRECTIONS[::-1], [10, 200, "-135", "+y", None, "30"]):
    task = jnp.stack([jnp.asarray(task_vector(d)) for d in directions])
    state = reset(jax.random.split(jax.random.PRNGKey(3), n), task)
    state = state.replace(pipeline_state=jnp.tile(jnp.concatenate([jnp.zeros(2), V]), (n, 1)))
    for _ in range(3):
      state = step(state, action)
      expected = [_expected_task_term(d, V) for d in directions]
      np.testing.assert_allclose(state.metrics["task_velocity"], expected, rtol=1e-5, atol=1e-5)
  assert traces == {"reset": 1, "step": 1}
