"""A point mass in the plane with the Ant tasks' semantics, in pure JAX: tests that must learn run here.

State: position p and velocity v in R^2. Action a in [-1, 1]^2 is a force:
``v' = v + dt * (max_accel * a - damping * v)``, ``p' = p + dt * v'``.
Reward: the task term of ``hyperjax.envs.tasks`` on v' (speed in any direction for the source task,
velocity along u for a target task) + healthy reward - ctrl_cost * ||a||^2.
Terminates (unhealthy) when the point leaves the square arena ``|p|_inf > arena``.
Observation: ``[v, p / arena]`` (4 dims).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

from hyperjax.envs import tasks


class PointMass(Env):
  """The cheap task: same reward semantics and State layout as the MJX Ant."""

  def __init__(
      self,
      task=None,
      dt: float = 0.1,
      max_accel: float = 4.0,
      damping: float = 1.0,
      ctrl_cost_weight: float = 0.1,
      healthy_reward: float = 0.0,
      arena: float = 200.0,
      reset_noise_scale: float = 0.1,
  ):
    self.default_task = jnp.asarray(tasks.SOURCE_TASK if task is None else task, jnp.float32)
    self._dt = dt
    self._max_accel = max_accel
    self._damping = damping
    self._ctrl_cost_weight = ctrl_cost_weight
    self._healthy_reward = healthy_reward
    self._arena = arena
    self._reset_noise_scale = reset_noise_scale

  @property
  def dt(self) -> float:
    return self._dt

  @property
  def observation_size(self) -> int:
    return 4

  @property
  def action_size(self) -> int:
    return 2

  @property
  def backend(self) -> str:
    return "jax"

  def _obs(self, x: jax.Array) -> jax.Array:
    return jnp.concatenate([x[2:], x[:2] / self._arena])

  def reset(self, rng: jax.Array, task: jax.Array | None = None) -> State:
    x = self._reset_noise_scale * jax.random.normal(rng, (4,))
    zero = jnp.zeros((), jnp.float32)
    task = self.default_task if task is None else jnp.asarray(task, jnp.float32)
    metrics = dict(speed=zero, task_velocity=zero, x_position=x[0], y_position=x[1])
    return State(x, self._obs(x), zero, zero, metrics, {"task": task})

  def step(self, state: State, action: jax.Array) -> State:
    action = jnp.clip(action, -1.0, 1.0)
    x = state.pipeline_state
    vel = x[2:] + self._dt * (self._max_accel * action - self._damping * x[2:])
    pos = x[:2] + self._dt * vel
    x = jnp.concatenate([pos, vel])
    task_vel = tasks.task_velocity(state.info["task"], vel)
    ctrl_cost = self._ctrl_cost_weight * jnp.sum(jnp.square(action))
    reward = task_vel + self._healthy_reward - ctrl_cost
    done = jnp.where(jnp.max(jnp.abs(pos)) > self._arena, 1.0, 0.0)
    metrics = dict(
        speed=jnp.linalg.norm(vel),
        task_velocity=task_vel,
        x_position=pos[0],
        y_position=pos[1],
    )
    return state.replace(pipeline_state=x, obs=self._obs(x), reward=reward, done=done,
                         metrics=metrics)
