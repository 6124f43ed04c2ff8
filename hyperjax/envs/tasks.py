"""Tasks as data: the source task and the directional target tasks share one reward formula.

A task is a float32 vector ``[w_speed, u_x, u_y]`` and the reward's task term is
``w_speed * ||v_xy|| + u . v_xy``. The source task is ``[1, 0, 0]`` (planar speed in any
direction); the target task for direction ``u`` is ``[0, u_x, u_y]``. Because the task is an
array in the env state, one compiled step serves every direction and directions can be vmapped.
"""

from __future__ import annotations

import math
from typing import Union

import jax.numpy as jnp
import numpy as np

Direction = Union[None, str, int, float]

NAMED_DIRECTIONS = {"+x": 0.0, "-x": 180.0, "+y": 90.0, "-y": 270.0}
VALID_FORMS = "'+x', '-x', '+y', '-y', or an angle in degrees such as 30 or '-135'"
SOURCE_TASK = np.array([1.0, 0.0, 0.0], np.float32)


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
  """A short name for a direction: 'any' for the source task, '+x' etc., or the angle."""
  angle = parse_direction(direction)
  if angle is None:
    return "any"
  for name, a in NAMED_DIRECTIONS.items():
    if math.isclose(angle % 360.0, a):
      return name
  return f"{angle:g}"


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
