"""Direction parsing, task vectors, the task reward term and the env registry's argument checks."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from hyperjax.envs import (VALID_FORMS, direction_label, make_env, parse_direction, task_vector,
                           task_velocity)
from hyperjax.envs.tasks import SOURCE_TASK

S = math.sqrt(0.5)

GOOD = [
    # direction, angle in degrees, task vector [w_speed, u_x, u_y]
    ("+x", 0.0, [0.0, 1.0, 0.0]),
    ("-x", 180.0, [0.0, -1.0, 0.0]),
    ("+y", 90.0, [0.0, 0.0, 1.0]),
    ("-y", 270.0, [0.0, 0.0, -1.0]),
    (" +X ", 0.0, [0.0, 1.0, 0.0]),
    (45, 45.0, [0.0, S, S]),
    ("30", 30.0, [0.0, math.cos(math.pi / 6), 0.5]),
    ("-135", -135.0, [0.0, -S, -S]),
    (np.float32(90.0), 90.0, [0.0, 0.0, 1.0]),
    (None, None, [1.0, 0.0, 0.0]),
]


@pytest.mark.parametrize("direction,angle,vector", GOOD)
def test_parse_direction_and_task_vector(direction, angle, vector):
  assert parse_direction(direction) == angle
  task = task_vector(direction)
  assert task.dtype == np.float32 and task.shape == (3,)
  np.testing.assert_allclose(task, vector, atol=1e-7)


def test_axis_directions_have_exact_zeros():
  # No rounding leak (cos(90deg) = 6e-17) into the other axis.
  assert task_vector("+y")[1] == 0.0 and task_vector("-x")[2] == 0.0
  assert task_vector(270)[1] == 0.0


def test_task_vector_returns_a_copy_of_the_source_task():
  task = task_vector(None)
  task[0] = 5.0
  np.testing.assert_array_equal(SOURCE_TASK, [1.0, 0.0, 0.0])


BAD = ["+z", "north", "", "  ", "nan", "-inf", float("nan"), float("inf"), -float("inf"), True,
       False, object(), [0.0], {"x": 1}, (1, 0), type(None)]


def _id(value):   # repr, but the same in every process (pytest-xdist collects in each worker)
  return "object()" if type(value) is object else repr(value)


@pytest.mark.parametrize("direction", BAD, ids=_id)
def test_bad_directions_raise_naming_the_valid_forms(direction):
  with pytest.raises(ValueError) as excinfo:
    parse_direction(direction)
  message = str(excinfo.value)
  assert VALID_FORMS in message
  for form in ("'+x'", "'-x'", "'+y'", "'-y'", "degrees"):
    assert form in message
  with pytest.raises(ValueError):
    task_vector(direction)


def test_direction_label():
  assert direction_label(None) == "any"
  assert direction_label("+x") == "+x"
  assert direction_label(-90) == "-y"
  assert direction_label(450) == "+y"
  assert direction_label("30") == "30"
  # Whole turns dropped, sign kept: one direction, one label (figures group runs by it).
  assert [direction_label(a) for a in ("400", "-400", -45, "720.1", "-720")] == \
      ["40", "-40", "-45", "0.1", "+x"]
  assert direction_label("40.0000001") == "40.0000001"   # not "40": that is another direction


def test_task_velocity_hand_computed():
  v = jnp.array([3.0, -4.0])
  assert float(task_velocity(jnp.asarray(task_vector(None)), v)) == pytest.approx(5.0)
  assert float(task_velocity(jnp.asarray(task_vector("+x")), v)) == pytest.approx(3.0)
  assert float(task_velocity(jnp.asarray(task_vector("-x")), v)) == pytest.approx(-3.0)
  assert float(task_velocity(jnp.asarray(task_vector("+y")), v)) == pytest.approx(-4.0)
  assert float(task_velocity(jnp.asarray(task_vector("-y")), v)) == pytest.approx(4.0)
  assert float(task_velocity(jnp.asarray(task_vector(45)), v)) == pytest.approx(-S, rel=1e-6)
  # A mixed task weighs both terms; batched tasks and velocities broadcast on the last axis.
  mixed = jnp.array([0.5, 0.0, 2.0])
  assert float(task_velocity(mixed, v)) == pytest.approx(0.5 * 5.0 - 8.0)
  batch = jnp.stack([jnp.asarray(task_vector(d)) for d in (None, "+x", "-y")])
  np.testing.assert_allclose(task_velocity(batch, jnp.tile(v, (3, 1))), [5.0, 3.0, 4.0],
                             rtol=1e-6)


def test_make_env_unknown_name_lists_valid_names():
  with pytest.raises(ValueError, match="nope") as excinfo:
    make_env("nope")
  assert "ant" in str(excinfo.value) and "point" in str(excinfo.value)


def test_make_env_unknown_option():
  with pytest.raises(ValueError, match="foo") as excinfo:
    make_env("point", foo=1)
  assert "arena" in str(excinfo.value)  # lists the options that are accepted
  with pytest.raises(ValueError, match="foo"):
    make_env("ant", foo=1)


def test_make_env_bad_direction_and_length():
  with pytest.raises(ValueError, match="expected"):
    make_env("point", direction="+z")
  with pytest.raises(ValueError, match="episode_length"):
    make_env("point", episode_length=0)


def test_make_env_point_sets_default_task_and_length():
  env = make_env("point", direction="-y", episode_length=7)
  assert env.episode_length == 7
  np.testing.assert_array_equal(env.unwrapped.default_task, [0.0, 0.0, -1.0])
  assert make_env("point").episode_length == 200
