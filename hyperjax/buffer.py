"""On-device circular replay buffer, time-major, with n-step returns computed at sample time.

Storage is ``(rows, num_envs, ...)``: row ``t`` holds the transitions of all envs at one
iteration, so consecutive rows of one env column are consecutive steps of that env and an n-step
return is a gather of ``n`` rows (no per-step bookkeeping). Writes are circular; sampling draws a
row among the valid ones (written, and with ``n - 1`` written rows after it) and an env column,
uniformly. The buffer is a pytree in the scanned carry and is donated with it.

Memory: ``capacity * (2 * obs_size + action_size + 3) * 4`` bytes per seed; under ``vmap`` over
S seeds it is S times that.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class BufferState:
  data: dict          # obs, action, reward, next_obs, terminated, done: (rows, num_envs, ...)
  pos: jax.Array      # next row to write
  count: jax.Array    # rows written so far, at most ``rows``


class Batch(NamedTuple):
  obs: jax.Array
  action: jax.Array
  reward: jax.Array     # n-step discounted sum of rewards, sum_{k<m} gamma^k r_{t+k}
  next_obs: jax.Array   # the state reached after m steps, s_{t+m}
  discount: jax.Array   # gamma^m * (1 - terminated_{t+m-1}): 0 after a terminal state


class Buffer(NamedTuple):
  init: callable
  add: callable
  sample: callable
  rows: int


def make_buffer(capacity: int, num_envs: int, obs_size: int, action_size: int,
                batch_size: int, n_step: int = 1) -> Buffer:
  """Builds ``init() / add(state, transition) / sample(state, key, gamma)``.

  Args:
    capacity: transitions held (rounded down to a multiple of ``num_envs``).
    batch_size: transitions per ``sample``.
    n_step: length of the returns (1 gives the paper's eq. 1 target).

  Raises:
    ValueError: when the sizes cannot work.
  """
  for name, value in (("capacity", capacity), ("num_envs", num_envs), ("batch_size", batch_size),
                      ("n_step", n_step)):
    if value <= 0:
      raise ValueError(f"{name} must be positive, got {value}")
  rows = capacity // num_envs
  if rows < n_step + 1:
    raise ValueError(f"buffer capacity {capacity} holds {rows} rows of {num_envs} envs; it needs "
                     f"at least n_step + 1 = {n_step + 1} rows")
  if batch_size > rows * num_envs:
    raise ValueError(f"batch_size {batch_size} is larger than the buffer capacity "
                     f"{rows * num_envs}")

  def init() -> BufferState:
    z = lambda *shape: jnp.zeros((rows, num_envs) + shape, jnp.float32)
    data = dict(obs=z(obs_size), action=z(action_size), reward=z(), next_obs=z(obs_size),
                terminated=z(), done=z())
    return BufferState(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))

  def add(state: BufferState, transition: dict) -> BufferState:
    data = {k: v.at[state.pos].set(transition[k].astype(v.dtype)) for k, v in state.data.items()}
    return BufferState(data, (state.pos + 1) % rows, jnp.minimum(state.count + 1, rows))

  def sample(state: BufferState, key: jax.Array, gamma: jax.Array,
             pending: dict | None = None) -> Batch:
    """A batch of ``batch_size`` n-step transitions. ``pending``: a transition not written yet,
    sampled as if ``add(state, pending)`` had come first (the same batch, bitwise), read from
    the arrays as they are with that row laid over them. So the write can come after every read
    of the arrays, and XLA updates them in place instead of copying them (on the CPU it copied
    four of the six arrays every iteration when the reads followed the write)."""
    if pending is not None:
      new_row = state.pos
      state = BufferState(state.data, (state.pos + 1) % rows, jnp.minimum(state.count + 1, rows))
    key_row, key_env = jax.random.split(key)
    # Valid start rows: the oldest ``count - n_step + 1`` rows (each followed by n-1 written rows).
    offset = jax.random.randint(key_row, (batch_size,), 0, jnp.maximum(state.count - n_step + 1, 1))
    row0 = (state.pos - state.count + offset) % rows
    env = jax.random.randint(key_env, (batch_size,), 0, num_envs)

    def get(name, k):
      row = (row0 + k) % rows
      value = state.data[name][row, env]
      if pending is None:
        return value
      new = pending[name].astype(value.dtype)[env]
      return jnp.where((row == new_row).reshape((batch_size,) + (1,) * (value.ndim - 1)),
                       new, value)

    reward = jnp.zeros((batch_size,), jnp.float32)
    discount = jnp.zeros((batch_size,), jnp.float32)
    next_obs = get("next_obs", 0)
    alive = jnp.ones((batch_size,), jnp.float32)   # no episode end among steps < k
    gamma_k = jnp.ones((batch_size,), jnp.float32)
    for k in range(n_step):
      r, term, done = get("reward", k), get("terminated", k), get("done", k)
      reward = reward + alive * gamma_k * r
      live = alive > 0
      next_obs = jnp.where(live[:, None], get("next_obs", k), next_obs) if k else next_obs
      discount = jnp.where(live, gamma_k * gamma * (1.0 - term), discount)
      gamma_k = gamma_k * gamma
      alive = alive * (1.0 - done)
    return Batch(get("obs", 0), get("action", 0), reward, next_obs, discount)

  return Buffer(init, add, sample, rows)
