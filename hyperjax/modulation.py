"""How a high-level policy's output changes one layer of a frozen low-level policy.

A modulated layer computes ``h_out = act(x @ W + b)`` with frozen ``W, b`` (the LLP's) and
per-sample modulation parameters ``theta`` (the HLP's action, shape ``(..., size)``). Each variant
says how many parameters it needs, what the HLP head's *bias* starts at, and how ``theta`` enters:

- ``hadamard`` (the paper): ``h_out = act(x W + b) * theta``; identity at ``theta = 1``.
- ``film``: ``h_out = act(x W + b) * (1 + gamma) + beta``; identity at ``gamma = beta = 0``.
- ``film-pre``: FiLM where Perez et al. (2018) put it, between the normalisation and the
  nonlinearity: ``h_out = relu(LN(x W + b) * (1 + gamma) + beta)``; identity at
  ``gamma = beta = 0``. Unlike ``film`` its output stays in the ReLU's range, so the next frozen
  layer never sees the negative inputs that ``film``'s shift can give it.
- ``bias``: ``h_out = act(x W + b + beta)``; identity at ``beta = 0``.
- ``lora``: ``h_out = act(x (W + A B) + b)``, rank-r ``A (in, r)``, ``B (r, out)``; identity at
  ``B = 0`` (``A`` starts random so that the gradient w.r.t. ``B`` is non-zero).
- ``full``: ``h_out = act(x W' + b')`` with the whole ``W' = W + dW``, ``b' = b + db`` generated;
  identity at ``dW = db = 0``.

The HLP emits ``theta = offset + head(z)`` where the head's kernel starts at zero, so every variant
starts exactly at the frozen LLP (``offset`` is 1 for hadamard, 0 otherwise; ``head_bias_init``
gives the head's initial bias).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp

MODULATIONS = ("hadamard", "film", "film-pre", "bias", "lora", "full")


@dataclasses.dataclass(frozen=True)
class Modulation:
  """One variant: sizes, identity start, and the modulated layer's forward pass."""
  name: str
  size_fn: Callable[[int, int], int]
  offset: float
  # (x, kernel, bias, act, theta, fan_in, fan_out) -> h_out; act is the layer's relu(LN(.)), with
  # act.norm and act.nonlinearity its two parts (networks._activation).
  layer_fn: Callable
  head_bias_init_fn: Callable | None = None  # (key, fan_in, fan_out) -> (size,)

  def size(self, fan_in: int, fan_out: int) -> int:
    return self.size_fn(fan_in, fan_out)

  def head_bias_init(self, key: jax.Array, fan_in: int, fan_out: int) -> jax.Array:
    if self.head_bias_init_fn is None:
      return jnp.zeros((self.size(fan_in, fan_out),), jnp.float32)
    return self.head_bias_init_fn(key, fan_in, fan_out)

  def __call__(self, x, kernel, bias, act, theta, fan_in, fan_out):
    return self.layer_fn(x, kernel, bias, act, theta, fan_in, fan_out)


def _hadamard(x, kernel, bias, act, theta, fan_in, fan_out):
  return act(x @ kernel + bias) * theta


def _film(x, kernel, bias, act, theta, fan_in, fan_out):
  gamma, beta = theta[..., :fan_out], theta[..., fan_out:]
  return act(x @ kernel + bias) * (1.0 + gamma) + beta


def _film_pre(x, kernel, bias, act, theta, fan_in, fan_out):
  gamma, beta = theta[..., :fan_out], theta[..., fan_out:]
  return act.nonlinearity(act.norm(x @ kernel + bias) * (1.0 + gamma) + beta)


def _bias(x, kernel, bias, act, theta, fan_in, fan_out):
  return act(x @ kernel + bias + theta)


def make_lora(rank: int = 4) -> Modulation:
  """A rank-``rank`` weight delta ``A B`` generated per sample."""

  def layer(x, kernel, bias, act, theta, fan_in, fan_out):
    a = theta[..., : fan_in * rank].reshape(theta.shape[:-1] + (fan_in, rank))
    b = theta[..., fan_in * rank:].reshape(theta.shape[:-1] + (rank, fan_out))
    xa = jnp.einsum("...i,...ir->...r", x, a)
    return act(x @ kernel + bias + jnp.einsum("...r,...ro->...o", xa, b))

  def head_bias_init(key, fan_in, fan_out):
    a = jax.random.normal(key, (fan_in * rank,)) / jnp.sqrt(fan_in)
    return jnp.concatenate([a, jnp.zeros((rank * fan_out,))]).astype(jnp.float32)

  return Modulation("lora", lambda i, o: rank * (i + o), 0.0, layer, head_bias_init)


def _full(x, kernel, bias, act, theta, fan_in, fan_out):
  delta_w = theta[..., : fan_in * fan_out].reshape(theta.shape[:-1] + (fan_in, fan_out))
  delta_b = theta[..., fan_in * fan_out:]
  return act(x @ kernel + jnp.einsum("...i,...io->...o", x, delta_w) + bias + delta_b)


def get_modulation(name: str, lora_rank: int = 4) -> Modulation:
  """The variant called ``name`` (one of MODULATIONS)."""
  if name == "hadamard":
    return Modulation("hadamard", lambda i, o: o, 1.0, _hadamard)
  if name == "film":
    return Modulation("film", lambda i, o: 2 * o, 0.0, _film)
  if name == "film-pre":
    return Modulation("film-pre", lambda i, o: 2 * o, 0.0, _film_pre)
  if name == "bias":
    return Modulation("bias", lambda i, o: o, 0.0, _bias)
  if name == "lora":
    if lora_rank <= 0:
      raise ValueError(f"lora_rank must be positive, got {lora_rank}")
    return make_lora(lora_rank)
  if name == "full":
    return Modulation("full", lambda i, o: i * o + o, 0.0, _full)
  raise ValueError(f"unknown modulation {name!r}: expected one of {', '.join(MODULATIONS)}")
