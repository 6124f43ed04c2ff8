"""Running observation statistics (parallel Welford), applied as ``(obs - mean) / std``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class RunningStats:
  mean: jax.Array
  var: jax.Array
  count: jax.Array


def init_stats(size: int) -> RunningStats:
  return RunningStats(jnp.zeros((size,)), jnp.ones((size,)), jnp.zeros(()))


def update_stats(stats: RunningStats, batch: jax.Array) -> RunningStats:
  """Merges the statistics of ``batch`` (N, size) into ``stats`` (Chan et al.'s parallel update)."""
  n = jnp.asarray(batch.shape[0], jnp.float32)
  mean_b, var_b = jnp.mean(batch, 0), jnp.var(batch, 0)
  total = stats.count + n
  delta = mean_b - stats.mean
  mean = stats.mean + delta * n / total
  m2 = stats.var * stats.count + var_b * n + jnp.square(delta) * stats.count * n / total
  return RunningStats(mean, m2 / total, total)


def normalize(stats: RunningStats | None, obs: jax.Array, clip: float = 10.0) -> jax.Array:
  """``clip((obs - mean) / std)``; identity when ``stats`` is None (normalisation off)."""
  if stats is None:
    return obs
  return jnp.clip((obs - stats.mean) * jax.lax.rsqrt(stats.var + 1e-6), -clip, clip)
