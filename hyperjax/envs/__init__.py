"""Environments: the MJX Ant source and directional target tasks, and a cheap point-mass task.

``make_env(name, direction=None, **options)`` returns a single (unbatched) Brax-style env with
episode limit and auto-reset (see ``wrappers.EpisodeAutoReset``); vmap ``reset``/``step`` for a
batch. The task (source or direction) is data in ``state.info['task']``: pass ``task=`` to
``reset`` to choose it per env without recompiling. ``task_set`` other than "any" draws the task
per env and episode instead, and ``observe_task`` appends its direction to the observation (see
``hyperjax.envs.multitask``).
"""

from __future__ import annotations

import contextlib
import io


def _import_mjx_quietly() -> None:
  """MuJoCo's MJX prints "Failed to import warp: No module named 'warp'" (and the same for
  mujoco_warp) to stdout on import when the optional MuJoCo Warp backend is not installed: noise
  on every command, as this project does not use it. Anything else it prints is passed on."""
  buf = io.StringIO()
  with contextlib.redirect_stdout(buf):
    import mujoco.mjx  # noqa: F401  pylint: disable=unused-import,import-outside-toplevel
  rest = [line for line in buf.getvalue().splitlines() if "No module named 'warp'" not in line]
  if rest:
    print("\n".join(rest))


_import_mjx_quietly()

from hyperjax.envs.multitask import ObserveTask, TaskSampler, episode_env
from hyperjax.envs.tasks import (TASK_SETS, VALID_FORMS, check_task_set, direction_label,
                                 parse_direction, task_label, task_vector, task_velocity)
from hyperjax.envs.wrappers import EpisodeAutoReset

ENV_NAMES = ("ant", "point")
DEFAULT_EPISODE_LENGTH = {"ant": 1000, "point": 200}


def make_env(name: str, direction=None, episode_length: int | None = None, task_set: str = "any",
             observe_task: bool = False, **options):
  """Builds an env: ``name`` in ENV_NAMES; ``direction`` None (source task) or a target direction.

  Args:
    name: "ant" (Brax Ant on MJX) or "point" (pure-JAX point mass).
    direction: None for the source task (planar speed in any direction), else one of
      '+x', '-x', '+y', '-y' or an angle in degrees.
    episode_length: time limit; defaults to 1000 for ant and 200 for point.
    task_set: "any" (the task is ``direction``'s), or "directions" / "axes": a task drawn from the
      set per env and per episode (``direction`` must be None); see ``tasks.TASK_SETS``.
    observe_task: append the task's direction ``[u_x, u_y]`` to the observation (2 more dims).
    **options: passed to the env's constructor (e.g. ``contact_forces=True`` for ant).

  Raises:
    ValueError: for an unknown env name, direction, task set or option.
  """
  if name not in ENV_NAMES:
    raise ValueError(f"unknown env {name!r}: expected one of {', '.join(ENV_NAMES)}")
  task = task_vector(direction)
  check_task_set(task_set, direction)
  if name == "ant":
    from hyperjax.envs.ant import AntTask as env_cls
  else:
    from hyperjax.envs.point import PointMass as env_cls
  import inspect
  accepted = set(inspect.signature(env_cls.__init__).parameters) - {"self", "task"}
  unknown = sorted(set(options) - accepted)
  if unknown:
    raise ValueError(f"unknown option(s) {', '.join(unknown)} for env {name!r}: expected "
                     f"{', '.join(sorted(accepted))}")
  env = env_cls(task=task, **options)
  if observe_task:
    env = ObserveTask(env)
  length = DEFAULT_EPISODE_LENGTH[name] if episode_length is None else episode_length
  env = EpisodeAutoReset(env, length)
  if task_set != "any":
    env = TaskSampler(env, task_set, observe_task)
  return env


__all__ = ["make_env", "ENV_NAMES", "TASK_SETS", "parse_direction", "task_vector", "task_velocity",
           "direction_label", "task_label", "check_task_set", "VALID_FORMS", "EpisodeAutoReset",
           "ObserveTask", "TaskSampler", "episode_env"]
