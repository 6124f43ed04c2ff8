"""Replay buffer: circular writes, valid-only sampling, n-step returns by hand."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hyperjax.buffer import Batch, make_buffer


def _sample_many(buf, state, gamma, times=64):
  batches = [buf.sample(state, jax.random.PRNGKey(i), jnp.float32(gamma)) for i in range(times)]
  return Batch(*[jnp.concatenate(xs) for xs in zip(*batches)])


def _transition(t, num_envs=2, done=None, terminated=None):
  z = jnp.zeros((num_envs,))
  return dict(obs=jnp.full((num_envs, 1), float(t)), action=jnp.full((num_envs, 1), float(t)),
              reward=z + t, next_obs=jnp.full((num_envs, 1), t + 1.0),
              terminated=z if terminated is None else terminated, done=z if done is None else done)


def test_circular_writes_and_valid_sampling():
  buf = make_buffer(capacity=8, num_envs=2, obs_size=1, action_size=1, batch_size=8)
  assert buf.rows == 4
  state = buf.init()
  for t in range(3):
    state = buf.add(state, _transition(t))
  assert int(state.count) == 3 and int(state.pos) == 3
  batch = _sample_many(buf, state, 0.9)
  assert set(np.unique(batch.obs)) == {0.0, 1.0, 2.0}   # the unwritten row 3 is never drawn
  for t in range(3, 7):   # wrap around: rows now hold t = 4, 5, 6 and 3 was overwritten
    state = buf.add(state, _transition(t))
  assert int(state.count) == 4 and int(state.pos) == 3
  batch = _sample_many(buf, state, 0.9)
  assert set(np.unique(batch.obs)) == {3.0, 4.0, 5.0, 6.0}
  np.testing.assert_array_equal(batch.obs[:, 0], batch.reward)   # fields stay aligned


def test_sampling_a_pending_row_is_sampling_after_writing_it():
  """sample(state, key, gamma, pending=row) draws bitwise the batch of sample(add(state, row),
  key, gamma): before the buffer is full, after it wraps (the pending row then replaces the
  oldest), and with episode ends inside the n-step windows."""
  buf = make_buffer(capacity=12, num_envs=3, obs_size=2, action_size=1, batch_size=12, n_step=3)
  state = buf.init()
  rng = np.random.default_rng(0)
  for t in range(9):
    row = dict(obs=jnp.asarray(rng.normal(size=(3, 2)), jnp.float32),
               action=jnp.asarray(rng.normal(size=(3, 1)), jnp.float32),
               reward=jnp.asarray(rng.normal(size=3), jnp.float32),
               next_obs=jnp.asarray(rng.normal(size=(3, 2)), jnp.float32),
               terminated=jnp.asarray(rng.random(3) < 0.2, jnp.float32),
               done=jnp.asarray(rng.random(3) < 0.3, jnp.float32))
    for i in range(4):
      key, gamma = jax.random.PRNGKey(10 * t + i), jnp.float32(0.9)
      overlaid = buf.sample(state, key, gamma, pending=row)
      written = buf.sample(buf.add(state, row), key, gamma)
      for a, b in zip(overlaid, written):
        np.testing.assert_array_equal(a, b)
    state = buf.add(state, row)
  assert int(state.count) == 4   # it wrapped: 9 rows into 4


def test_n_step_return_stops_at_episode_end():
  gamma = 0.5
  buf = make_buffer(capacity=10, num_envs=1, obs_size=1, action_size=1, batch_size=10, n_step=3)
  state = buf.init()
  ones = jnp.ones((1,))
  # Steps t = 0..4, rewards 1, 2, 4, 8, 16; episode ends (truncated) after t = 1.
  for t, r in enumerate([1.0, 2.0, 4.0, 8.0, 16.0]):
    tr = _transition(t, 1, done=ones if t == 1 else None)
    tr["reward"] = jnp.array([r])
    state = buf.add(state, tr)
  batch = _sample_many(buf, state, gamma)
  by_start = {float(o): (float(r), float(n), float(d)) for o, r, n, d in
              zip(batch.obs[:, 0], batch.reward, batch.next_obs[:, 0], batch.discount)}
  assert set(by_start) == {0.0, 1.0, 2.0}   # starts 3 and 4 lack 2 following steps
  # t=0: 1 + 0.5 * 2, stops at the truncation after t=1: bootstrap from s_2 with gamma^2.
  assert by_start[0.0] == pytest.approx((2.0, 2.0, 0.25))
  assert by_start[1.0] == pytest.approx((2.0, 2.0, 0.5))
  # t=2: 4 + 0.5 * 8 + 0.25 * 16 = 12, bootstrap from s_5 with gamma^3.
  assert by_start[2.0] == pytest.approx((12.0, 5.0, 0.125))


def test_terminal_in_n_step_window_has_zero_discount():
  buf = make_buffer(capacity=10, num_envs=1, obs_size=1, action_size=1, batch_size=10, n_step=2)
  state = buf.init()
  ones = jnp.ones((1,))
  for t in range(3):
    state = buf.add(state, _transition(t, 1, done=ones if t == 0 else None,
                                       terminated=ones if t == 0 else None))
  batch = _sample_many(buf, state, 0.9)
  d = {float(o): float(x) for o, x in zip(batch.obs[:, 0], batch.discount)}
  assert d[0.0] == 0.0 and d[1.0] == pytest.approx(0.81)


@pytest.mark.parametrize("kwargs, match", [
    (dict(capacity=4, num_envs=2, batch_size=16), "larger than the buffer"),
    (dict(capacity=2, num_envs=2, batch_size=1), "rows"),
    (dict(capacity=0, num_envs=2, batch_size=1), "positive"),
])
def test_bad_sizes_raise(kwargs, match):
  with pytest.raises(ValueError, match=match):
    make_buffer(obs_size=1, action_size=1, **kwargs)
