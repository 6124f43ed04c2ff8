"""Tasks as data: the source task and the directional target tasks share one reward formula.

A task is a float32 vector ``[w_speed, u_x, u_y]`` and the reward's task term is
``w_speed * ||v_xy|| + u . v_xy``. The source task is ``[1, 0, 0]`` (planar speed in any
direction); the target task for direction ``u`` is ``[0, u_x, u_y]``. Because the task is an
array in the env state, one compiled step serves every direction and directions can be vmapped.

Pretraining may also draw its task per env and episode from a task set (``TASK_SETS``, see
``draw_task`` and ``hyperjax.envs.multitask``).
"""

from __future__ import annotations

import math
from typing import Union

import jax
import jax.numpy as jnp
import numpy as np

Direction = Union[None, str, int, float]

NAMED_DIRECTIONS = {"+x": 0.0, "-x": 180.0, "+y": 90.0, "-y": 270.0}
VALID_FORMS = "'+x', '-x', '+y', '-y', or an angle in degrees such as 30 or '-135'"
SOURCE_TASK = np.array([1.0, 0.0, 0.0], np.float32)
# "any": the source task only; "directions": [0, cos a, sin a] with a ~ U[0, 360) degrees;
# "axes": one of +x, -x, +y, -y, uniformly.
TASK_SETS = ("any", "directions", "axes")
AXIS_TASKS = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]],
                      np.float32)


def parse_direction(direction: Direction) -> float | None:
  """Returns the direction's angle in degrees, or None for the source task (any direction).

  Raises:
    ValueError: for anything that is not a named direction or a finite angle.
  """
  if direction is None:
    return None
  if isinstance(direction, bool):
    raise ValueError(f"unknown direction {direction!r}: expected {VALID_FORMS}")
  if isinstance(direction, (int, float, np.integer, np.floating)):
    angle = float(direction)
  elif isinstance(direction, str):
    text = direction.strip().lower()
    if text in NAMED_DIRECTIONS:
      return NAMED_DIRECTIONS[text]
    try:
      angle = float(text)
    except ValueError:
      raise ValueError(f"unknown direction {direction!r}: expected {VALID_FORMS}") from None
  else:
    raise ValueError(f"unknown direction {direction!r}: expected {VALID_FORMS}")
  if not math.isfinite(angle):
    raise ValueError(f"direction angle must be finite, got {direction!r}: expected {VALID_FORMS}")
  return angle


def direction_label(direction: Direction) -> str:
  """A short name for a direction: 'any' for the source task, '+x' etc., or the angle less its
  whole turns, sign kept ('400' -> '40', '-45' -> '-45'): one direction, one label."""
  angle = parse_direction(direction)
  if angle is None:
    return "any"
  for name, a in NAMED_DIRECTIONS.items():
    if math.isclose(angle % 360.0, a):
      return name
  # 12 digits: two angles a label cannot tell apart are one direction to parse_dirs (1e-9).
  return f"{math.fmod(angle, 360.0):.12g}"


def task_label(direction: Direction, task_set: str = "any") -> str:
  """The task's name in metrics: the direction's label, or the task set's name (direction None)."""
  if direction is None and task_set != "any":
    return task_set
  return direction_label(direction)


def check_task_set(task_set: str, direction: Direction = None) -> None:
  """Raises ValueError (one line) for an unknown task set, or one given with a fixed direction."""
  if task_set not in TASK_SETS:
    raise ValueError(f"unknown task_set {task_set!r}: expected one of {', '.join(TASK_SETS)}")
  if task_set != "any" and parse_direction(direction) is not None:
    raise ValueError(f"task_set {task_set!r} draws the pretraining tasks, but direction "
                     f"{direction!r} fixes one: use task_set 'any' with a direction")


def draw_task(task_set: str, key: jax.Array) -> jnp.ndarray:
  """One task vector drawn from ``task_set`` (jittable; ``task_set`` is static).

  "any" gives the source task; "directions" ``[0, cos a, sin a]`` with ``a ~ U[0, 2 pi)``; "axes"
  one of the four rows of ``AXIS_TASKS`` (exact zeros off the axis), uniformly.
  """
  if task_set == "any":
    return jnp.asarray(SOURCE_TASK)
  if task_set == "directions":
    angle = jax.random.uniform(key, (), jnp.float32, 0.0, 2.0 * math.pi)
    return jnp.stack([jnp.zeros((), jnp.float32), jnp.cos(angle), jnp.sin(angle)])
  if task_set == "axes":
    return jnp.asarray(AXIS_TASKS)[jax.random.randint(key, (), 0, len(AXIS_TASKS))]
  raise ValueError(f"unknown task_set {task_set!r}: expected one of {', '.join(TASK_SETS)}")


def task_vector(direction: Direction) -> np.ndarray:
  """The task vector ``[w_speed, u_x, u_y]`` for a direction (None: the source task)."""
  angle = parse_direction(direction)
  if angle is None:
    return SOURCE_TASK.copy()
  rad = math.radians(angle)
  ux, uy = math.cos(rad), math.sin(rad)
  # Exact zeros for the axis directions, so that e.g. +y has no x component from rounding.
  ux, uy = (0.0 if abs(ux) < 1e-12 else ux), (0.0 if abs(uy) < 1e-12 else uy)
  return np.array([0.0, ux, uy], np.float32)


def task_velocity(task: jnp.ndarray, velocity_xy: jnp.ndarray) -> jnp.ndarray:
  """The task term of the reward: ``w_speed * ||v_xy|| + u . v_xy`` (the paper's speed rewards)."""
  speed = jnp.linalg.norm(velocity_xy, axis=-1)
  return task[..., 0] * speed + jnp.sum(task[..., 1:] * velocity_xy, axis=-1)
