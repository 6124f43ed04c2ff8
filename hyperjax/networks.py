"""Networks as pure functions over plain parameter trees: the LLP actor with modulation points,
the twin-critic ensemble, and the HLP hypernetwork.

Plain pytrees (dicts of arrays) rather than ``flax.linen`` modules because a modulated forward pass
must reach inside each layer (``modulation.Modulation`` replaces the layer's computation), and the
checkpoint of a frozen LLP is then just its parameter tree.

Layer: ``z = x W + b``; with ``layer_norm`` ``z <- LN(z)``; ``h = relu(z)``.
Actor: hidden layers, then ``tanh(h W_out + b_out)`` (actions in [-1, 1]).
Critic: ``Q(s, a) = MLP([s, a])``, two independent copies vmapped (an ensemble, STYLE 4).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import jax
import jax.numpy as jnp

from hyperjax.modulation import Modulation

Params = dict


def dense_init(key: jax.Array, fan_in: int, fan_out: int, scale: float = 1.0) -> Params:
  """LeCun-normal kernel times ``scale``, zero bias."""
  kernel = jax.nn.initializers.lecun_normal()(key, (fan_in, fan_out), jnp.float32) * scale
  return {"kernel": kernel, "bias": jnp.zeros((fan_out,), jnp.float32)}


def layer_norm(z: jax.Array, scale: jax.Array, bias: jax.Array, eps: float = 1e-5) -> jax.Array:
  mean = jnp.mean(z, axis=-1, keepdims=True)
  var = jnp.var(z, axis=-1, keepdims=True)
  return (z - mean) * jax.lax.rsqrt(var + eps) * scale + bias


def mlp_init(key: jax.Array, in_size: int, hidden: Sequence[int], out_size: int,
             use_layer_norm: bool, out_scale: float = 1.0) -> Params:
  """Parameters of an MLP: ``{'hidden': [layer, ...], 'out': layer}``."""
  keys = jax.random.split(key, len(hidden) + 1)
  layers, fan_in = [], in_size
  for k, width in zip(keys[:-1], hidden):
    layer = dense_init(k, fan_in, width)
    if use_layer_norm:
      layer["ln_scale"] = jnp.ones((width,), jnp.float32)
      layer["ln_bias"] = jnp.zeros((width,), jnp.float32)
    layers.append(layer)
    fan_in = width
  return {"hidden": layers, "out": dense_init(keys[-1], fan_in, out_size, out_scale)}


def dense(layer: Params, x: jax.Array, dtype=jnp.float32) -> jax.Array:
  """``x W + b``; a ``dtype`` other than float32 (bfloat16) multiplies in that precision and
  accumulates in float32 (mixed precision: parameters, biases and layer norms stay float32)."""
  if jnp.dtype(dtype) == jnp.float32:
    return x @ layer["kernel"] + layer["bias"]
  return jnp.dot(x.astype(dtype), layer["kernel"].astype(dtype),
                 preferred_element_type=jnp.float32) + layer["bias"]


def _activation(layer: Params):
  """The layer's ``relu(LN(z))`` (``relu(z)`` without layer norm); its ``norm`` attribute is the
  part before the nonlinearity, for modulations that act there (``film-pre``)."""
  def norm(z):
    if "ln_scale" in layer:
      z = layer_norm(z, layer["ln_scale"], layer["ln_bias"])
    return z

  def act(z):
    return jax.nn.relu(norm(z))
  act.norm = norm
  act.nonlinearity = jax.nn.relu
  return act


def mlp_hidden(params: Params, x: jax.Array,
               modulations: Mapping[int, tuple[Modulation, jax.Array]] | None = None,
               dtype=jnp.float32) -> jax.Array:
  """The last hidden representation; ``modulations[i] = (variant, theta)`` changes layer ``i``."""
  modulations = modulations or {}
  for i, layer in enumerate(params["hidden"]):
    act = _activation(layer)
    if i in modulations:
      variant, theta = modulations[i]
      fan_in, fan_out = layer["kernel"].shape
      x = variant(x, layer["kernel"], layer["bias"], act, theta, fan_in, fan_out)
    else:
      x = act(dense(layer, x, dtype))
  return x


def mlp_apply(params: Params, x: jax.Array, modulations=None, dtype=jnp.float32) -> jax.Array:
  h = mlp_hidden(params, x, modulations, dtype)
  return dense(params["out"], h, dtype)


def hidden_sizes(params: Params) -> list[tuple[int, int]]:
  """``(fan_in, fan_out)`` of each hidden layer: the modulation points."""
  return [tuple(layer["kernel"].shape) for layer in params["hidden"]]


# Actor -------------------------------------------------------------------------------------------

def actor_init(key, obs_size: int, action_size: int, hidden: Sequence[int],
               use_layer_norm: bool) -> Params:
  return mlp_init(key, obs_size, hidden, action_size, use_layer_norm)


def actor_apply(params: Params, obs: jax.Array, modulations=None) -> jax.Array:
  """pi(s) in [-1, 1]^A; with ``modulations`` the paper's modulated LLP pi(s; theta_pi, mu)."""
  return jnp.tanh(mlp_apply(params, obs, modulations))


# Twin critics ------------------------------------------------------------------------------------

def critic_init(key, obs_size: int, action_size: int, hidden: Sequence[int],
                use_layer_norm: bool, num_critics: int = 2, num_atoms: int = 0) -> Params:
  """``num_atoms`` > 0: each critic outputs the logits of a categorical return distribution
  (C51) instead of one value."""
  keys = jax.random.split(key, num_critics)
  out_size = num_atoms or 1
  return jax.vmap(lambda k: mlp_init(k, obs_size + action_size, hidden, out_size,
                                     use_layer_norm))(keys)


def critic_apply(params: Params, obs: jax.Array, action: jax.Array,
                 dtype=jnp.float32) -> jax.Array:
  """Q_j(s, a) for every critic j: shape ``(num_critics, ...)``; ``dtype``: see ``dense``."""
  return critic_outputs(params, obs, action, dtype)[..., 0]


def critic_outputs(params: Params, obs: jax.Array, action: jax.Array,
                   dtype=jnp.float32) -> jax.Array:
  """Every critic's output layer, shape ``(num_critics, ..., out)``: one value, or the logits
  over the atoms of a distributional critic."""
  x = jnp.concatenate([obs, action], axis=-1)
  return jax.vmap(lambda p: mlp_apply(p, x, dtype=dtype))(params)


def project_categorical(values: jax.Array, probs: jax.Array, support: jax.Array) -> jax.Array:
  """C51's projection (Bellemare et al., 2017) onto a fixed, evenly spaced ``support`` (K,).

  The distribution with atoms at ``values`` (..., K) and probabilities ``probs`` (..., K) becomes
  one on ``support``: each atom, clipped to ``[support[0], support[-1]]``, splits its mass between
  the two nearest support points in proportion to closeness (the "hat" weight
  ``max(0, 1 - |b_j - i|)``, with ``b_j`` the atom's position in units of the spacing). The
  (..., K, K) product is one fused multiply-reduce; a scatter-add would be the alternative.
  """
  num = support.shape[0]
  v_min, v_max = support[0], support[-1]
  position = (jnp.clip(values, v_min, v_max) - v_min) / ((v_max - v_min) / (num - 1))
  weight = jnp.maximum(0.0, 1.0 - jnp.abs(position[..., None, :]
                                          - jnp.arange(num, dtype=position.dtype)[:, None]))
  return jnp.sum(weight * probs[..., None, :], axis=-1)


# Hypernetwork HLP --------------------------------------------------------------------------------

def hyper_init(key, obs_size: int, hidden: Sequence[int], use_layer_norm: bool,
               targets: Mapping[int, tuple[Modulation, int, int]]) -> Params:
  """HLP mu(s): a trunk MLP and one zero-kernel head per modulated LLP layer.

  Args:
    targets: ``{layer index: (variant, fan_in, fan_out)}`` of the layers to modulate.
  """
  key_trunk, key_heads = jax.random.split(key)
  trunk = mlp_init(key_trunk, obs_size, hidden, 1, use_layer_norm)
  del trunk["out"]
  width = hidden[-1] if hidden else obs_size
  heads = {}
  for (index, (variant, fan_in, fan_out)), k in zip(
      sorted(targets.items()), jax.random.split(key_heads, max(len(targets), 1))):
    size = variant.size(fan_in, fan_out)
    heads[str(index)] = {"kernel": jnp.zeros((width, size), jnp.float32),
                         "bias": variant.head_bias_init(k, fan_in, fan_out)}
  return {"trunk": trunk, "heads": heads}


def hyper_apply(params: Params, obs: jax.Array,
                targets: Mapping[int, tuple[Modulation, int, int]]) -> dict:
  """theta_i = offset_i + head_i(trunk(s)) for each modulated layer i (the HLP's action)."""
  z = obs
  for layer in params["trunk"]["hidden"]:
    z = _activation(layer)(z @ layer["kernel"] + layer["bias"])
  out = {}
  for index, (variant, _, _) in targets.items():
    head = params["heads"][str(index)]
    out[index] = (variant, variant.offset + z @ head["kernel"] + head["bias"])
  return out
