"""Several source tasks: a task drawn per env and per episode, and the task in the observation.

``make_env(..., task_set=, observe_task=)`` stacks the wrappers as
``TaskSampler(EpisodeAutoReset(ObserveTask(base)))``; each is left out when it has nothing to do,
so the default env (task set "any", task not observed) is exactly ``EpisodeAutoReset(base)``.

- ``ObserveTask`` appends the task's direction ``info['task'][1:] = [u_x, u_y]`` to every
  observation (``[0, 0]`` for the speed task). Inside the auto-reset, so ``final_obs`` (the ``s'``
  of the last transition) carries the task the transition was collected under, and ``first_obs``
  carries the first task.
- ``TaskSampler`` draws ``info['task']`` from the task set at reset and again at every episode
  start (``done``), from a per-env key ``info['task_key']`` that is split only when ``done``; the
  observation the policy acts on next gets the new task. ``info['first_task']`` is the task of the
  first episode, which ``hyperjax.train`` restores with ``first_pipeline_state``/``first_obs``, so
  an eval env scores every eval point on the same task.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State, Wrapper

from hyperjax.envs.tasks import check_task_set, draw_task
from hyperjax.envs.wrappers import EpisodeAutoReset

TASK_OBS_SIZE = 2   # [u_x, u_y]


def _with_task(obs: jax.Array, task: jax.Array) -> jax.Array:
  return jnp.concatenate([obs, task[1:].astype(obs.dtype)], axis=-1)


class ObserveTask(Wrapper):
  """Appends ``info['task'][1:]`` (the task's direction) to the base env's observation."""

  @property
  def observation_size(self) -> int:
    return self.env.observation_size + TASK_OBS_SIZE

  def reset(self, rng: jax.Array, task: jax.Array | None = None) -> State:
    state = self.env.reset(rng, task)
    return state.replace(obs=_with_task(state.obs, state.info["task"]))

  def step(self, state: State, action: jax.Array) -> State:
    state = self.env.step(state, action)
    return state.replace(obs=_with_task(state.obs, state.info["task"]))


class TaskSampler(Wrapper):
  """Draws the task from ``task_set`` at every episode start; wraps an ``EpisodeAutoReset``.

  The ``task`` passed to ``reset`` is ignored: the env's tasks are those of its set. With
  ``observe_task`` the wrapped env must observe the task (``ObserveTask`` inside the auto-reset):
  after an auto-reset the observation's last two entries are set to the new task's direction.
  """

  def __init__(self, env, task_set: str, observe_task: bool = False):
    super().__init__(env)
    check_task_set(task_set)
    self.task_set = task_set
    self.observe_task = bool(observe_task)

  def reset(self, rng: jax.Array, task: jax.Array | None = None) -> State:
    del task   # drawn from the task set
    key_reset, key_task, key_draw = jax.random.split(rng, 3)
    task = draw_task(self.task_set, key_draw)
    state = self.env.reset(key_reset, task)
    return state.replace(info=dict(state.info, task_key=key_task, first_task=task))

  def step(self, state: State, action: jax.Array) -> State:
    state = self.env.step(state, action)
    done = state.done > 0
    key, key_draw = jax.random.split(state.info["task_key"])
    task = jnp.where(done, draw_task(self.task_set, key_draw), state.info["task"])
    info = dict(state.info, task=task, task_key=jnp.where(done, key, state.info["task_key"]))
    obs = state.obs
    if self.observe_task:   # unchanged where not done: the old task is already there
      obs = jnp.concatenate([obs[..., :-TASK_OBS_SIZE], task[1:].astype(obs.dtype)], axis=-1)
    return state.replace(obs=obs, info=info)


def episode_env(env):
  """The env below the episode wrappers (auto-reset, task sampler): one episode from ``reset``
  with the given task and no time limit, observing the task as the full env does."""
  while isinstance(env, (TaskSampler, EpisodeAutoReset)):
    env = env.env
  return env
