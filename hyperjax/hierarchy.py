"""Deeper and wider hyperarchies over frozen LLPs: two more policies for the one trainer.

DEPTH, ``make_cascade_policy``: ``levels`` levels; level 0 is the frozen LLP pi(s; theta_pi),
level 1 the paper's HLP mu_1(s; theta_1), whose action modulates the LLP's hidden layers (eq. 3),
and level k >= 2 a hypernetwork mu_k(s; theta_k) whose action modulates the hidden layers of level
k-1's *trunk*. The env action is computed top-down::

    theta_{L-1} = mu_{L-1}(s)
    theta_k     = mu_k(s; theta_{k+1})            k = L-2, ..., 1
    a           = pi(s; theta_pi, theta_1)        (eq. 3 with mu = theta_1)

``levels=2`` is exactly ``transfer.make_hlp_policy`` (tested). Which levels are trained: all of
1..L-1 by default (transfer from one frozen LLP, the DDPG objective of eq. 4 ascended w.r.t.
``theta_1 .. theta_{L-1}``); with ``frozen_levels=f`` levels 1..f are pretrained hypernetworks
taken from ``frozen['levels']`` and only f+1..L-1 are trained (eq. 4 w.r.t. those).

Every level's heads start with zero kernels (``modulation`` module), so at init each theta is its
variant's identity and the cascade computes the LLP's action bitwise. The price of stacking zero
heads: while level k-1's head kernels are zero its theta does not depend on its trunk, so at the
exact identity start the gradient w.r.t. levels >= 2 is zero; it becomes non-zero after the
first actor update has moved level 1's head kernels (the same second-order start as stacked
zero-initialised adapters). With ``frozen_levels >= 1`` (non-zero pretrained heads below) the top
level has a gradient from the first update.

WIDTH, ``make_mixture_policy`` (the paper's future work: an HLP that *softly indexes* several
LLPs): one HLP trunk z(s) with, for every LLP i, the heads of its modulation mu_i(s) and one
mixture head giving ``w(s) = softmax(z W_mix + b_mix)`` over the LLPs::

    a = sum_i w_i(s) * pi_i(s; theta_pi_i, mu_i(s))

``W_mix`` starts at zero and ``b_mix`` at equal values, so at init ``w`` is uniform and every
``mu_i`` is the identity: the policy starts at the uniform average of the unmodulated LLPs'
actions. Each LLP normalises observations with its own frozen statistics.

Frozen inputs (in no optimizer; the policy gradient flows through them):
- cascade: ``frozen = {'actor': llp params, 'obs_stats': RunningStats}`` (as for the HLP) plus,
  with ``frozen_levels = f``, ``'levels': [level 1, ..., level f]``, each
  ``{'params': hypernetwork params, 'obs_stats': RunningStats}`` (the statistics that level was
  trained with, e.g. a pretrained HLP's ``learner.policy`` and ``learner.obs_stats``).
- mixture: ``frozen = {'llps': ...}`` with ``{'actor', 'obs_stats'}`` per LLP, either a list
  (any architectures; a Python loop over the LLPs) or, when they share one architecture, one tree
  stacked on a leading LLP axis (``stack_llps``; the LLPs then run as one vmapped forward pass,
  one batched matmul per layer instead of ``num_llps`` small ones: faster to compile and run).
"""

from __future__ import annotations

from typing import Mapping, NamedTuple, Sequence

import jax
import jax.numpy as jnp

from hyperjax import networks
from hyperjax.ddpg import Policy
from hyperjax.modulation import Modulation, get_modulation
from hyperjax.normalize import RunningStats, normalize
from hyperjax.transfer import llp_apply

Targets = Mapping[int, tuple[Modulation, int, int]]   # {layer: (variant, fan_in, fan_out)}


def _llp_targets(cfg, llp_cfg, obs_size: int) -> dict:
  # Imported here because transfer.make_policy imports this module.
  from hyperjax.transfer import modulation_targets
  return modulation_targets(cfg, llp_cfg, obs_size)


def _init_heads(key: jax.Array, width: int, targets: Targets) -> dict:
  """One zero-kernel head per target layer (as ``networks.hyper_init``)."""
  heads = {}
  keys = jax.random.split(key, max(len(targets), 1))
  for (index, (variant, fan_in, fan_out)), k in zip(sorted(targets.items()), keys):
    heads[str(index)] = {"kernel": jnp.zeros((width, variant.size(fan_in, fan_out)), jnp.float32),
                         "bias": variant.head_bias_init(k, fan_in, fan_out)}
  return heads


def _thetas(heads: dict, z: jax.Array, targets: Targets) -> dict:
  """``theta_i = offset_i + z W_i + b_i`` for each target layer i: ``{i: (variant, theta_i)}``."""
  return {i: (variant, variant.offset + z @ heads[str(i)]["kernel"] + heads[str(i)]["bias"])
          for i, (variant, _, _) in targets.items()}


def hyper_apply_modulated(params: dict, x: jax.Array, targets: Targets,
                          trunk_modulations: Mapping | None = None) -> dict:
  """``networks.hyper_apply`` with the trunk's hidden layers modulated by the level above.

  ``mu_k(s; theta_{k+1})``: ``trunk_modulations = {trunk layer: (variant, theta)}``; with None it
  computes exactly what ``networks.hyper_apply`` computes.
  """
  return _thetas(params["heads"], networks.mlp_hidden(params["trunk"], x, trunk_modulations),
                 targets)


def _trunk_targets(obs_size: int, hidden: Sequence[int], variant: Modulation) -> dict:
  """Every hidden layer of a hypernetwork trunk with widths ``hidden``, as modulation targets."""
  sizes, fan_in = {}, obs_size
  for j, width in enumerate(hidden):
    sizes[j] = (variant, fan_in, width)
    fan_in = width
  return sizes


# Depth -------------------------------------------------------------------------------------------

class Level(NamedTuple):
  """Static description of one hypernetwork level: trunk widths and what its heads modulate."""
  hidden: tuple[int, ...]
  targets: dict   # {layer of the level below: (variant, fan_in, fan_out)}


def cascade_levels(cfg, llp_cfg, obs_size: int, levels: int,
                   hidden: Sequence[Sequence[int]] | None = None,
                   variant: str | None = None) -> list[Level]:
  """Levels 1..levels-1 (list index k-1 is level k); raises ValueError for a cascade that can't be.

  Args:
    hidden: trunk widths of each hypernetwork level, ``levels - 1`` tuples, level 1 first
      (None: ``cfg.hyper_hidden`` at every level).
    variant: how level k >= 2 modulates level k-1's trunk (None: ``cfg.modulation``); level 1
      modulates the LLP with ``cfg.modulation`` on ``cfg.modulate_layers``, as the HLP does.
  """
  if levels < 2:
    raise ValueError(f"a cascade needs levels >= 2 (the LLP and one hypernetwork), got {levels}")
  if hidden is None:
    hidden = [tuple(cfg.hyper_hidden)] * (levels - 1)
  if not all(isinstance(h, (tuple, list)) for h in hidden):
    raise ValueError(f"hidden takes one tuple of widths per hypernetwork level, got {hidden!r}")
  hidden = [tuple(h) for h in hidden]
  if len(hidden) != levels - 1:
    raise ValueError(f"hidden gives {len(hidden)} trunk(s), but {levels} levels have "
                     f"{levels - 1} hypernetworks")
  if any(w <= 0 for h in hidden for w in h):
    raise ValueError(f"hidden layer widths must be positive, got {hidden}")
  upper = get_modulation(variant or cfg.modulation, cfg.lora_rank)
  specs = [Level(hidden[0], _llp_targets(cfg, llp_cfg, obs_size))]
  for k in range(2, levels):
    if not hidden[k - 2]:
      raise ValueError(f"level {k - 1} has no hidden trunk layer for level {k} to modulate")
    specs.append(Level(hidden[k - 1], _trunk_targets(obs_size, hidden[k - 2], upper)))
  return specs


def _init_level(key: jax.Array, obs_size: int, level: Level, use_layer_norm: bool) -> dict:
  return networks.hyper_init(key, obs_size, level.hidden, use_layer_norm, level.targets)


def _shapes(tree):
  return jax.tree.map(lambda x: tuple(x.shape), tree)


def cascade_param_shapes(cfg, llp_cfg, obs_size: int, levels: int, hidden=None, variant=None,
                         frozen_levels: int = 0) -> dict:
  """Shapes of the trainable parameters of ``make_cascade_policy(...)`` (no arrays built)."""
  specs = cascade_levels(cfg, llp_cfg, obs_size, levels, hidden, variant)
  return {f"level_{k}": _shapes(jax.eval_shape(
              lambda key, s=specs[k - 1]: _init_level(key, obs_size, s, cfg.layer_norm),
              jax.random.PRNGKey(0)))
          for k in range(frozen_levels + 1, levels)}


def make_cascade_policy(cfg, llp_cfg, obs_size: int, levels: int,
                        hidden: Sequence[Sequence[int]] | None = None,
                        variant: str | None = None, frozen_levels: int = 0) -> Policy:
  """A ``levels``-level cascade over the frozen LLP (see the module docstring).

  Args:
    cfg: the transfer config (``modulation``, ``modulate_layers``, ``lora_rank``,
      ``hyper_hidden``, ``layer_norm``, ``obs_norm``). llp_cfg: the LLP's config.
    levels: 2 is the paper's HLP; 3 adds a hypernetwork that modulates the HLP's trunk; ...
    hidden, variant: see ``cascade_levels``.
    frozen_levels: levels 1..frozen_levels come from ``frozen['levels']`` and are not trained.

  Returns:
    A Policy whose trainable params are ``{'level_k': {'trunk', 'heads'}}`` for
    ``k = frozen_levels + 1, ..., levels - 1``.
  """
  specs = cascade_levels(cfg, llp_cfg, obs_size, levels, hidden, variant)
  if not 0 <= frozen_levels <= levels - 2:
    raise ValueError(f"frozen_levels must be in 0..{levels - 2} (at least the top level is "
                     f"trained), got {frozen_levels}")
  llp_obs_norm, obs_norm, use_layer_norm = llp_cfg.obs_norm, cfg.obs_norm, cfg.layer_norm

  def check_frozen_levels(frozen):
    given = frozen.get("levels", [])
    if len(given) != frozen_levels:
      raise ValueError(f"frozen_levels={frozen_levels}, but frozen['levels'] holds {len(given)} "
                       "level(s)")
    for k, level in enumerate(given, start=1):
      want = _shapes(jax.eval_shape(
          lambda key: _init_level(key, obs_size, specs[k - 1], use_layer_norm),
          jax.random.PRNGKey(0)))
      if _shapes(level["params"]) != want:
        raise ValueError(f"frozen level {k} does not have the shapes of this cascade's level {k} "
                         f"(hidden={specs[k - 1].hidden}, modulation, layer_norm)")

  def init(key, frozen):
    check_frozen_levels(frozen)
    # One key per level, whatever frozen_levels is: level k starts the same either way.
    keys = jax.random.split(key, levels - 1)
    return {f"level_{k}": _init_level(keys[k - 1], obs_size, specs[k - 1], use_layer_norm)
            for k in range(frozen_levels + 1, levels)}

  def apply(params, frozen, obs, obs_stats):
    """Top-down: theta_k = mu_k(s; theta_{k+1}), then a = pi(s; theta_pi, theta_1) (eq. 3)."""
    x = normalize(obs_stats, obs)
    theta = None
    for k in range(levels - 1, 0, -1):
      if k <= frozen_levels:
        level = frozen["levels"][k - 1]
        level_params = level["params"]
        level_x = normalize(level["obs_stats"] if obs_norm else None, obs)
      else:
        level_params, level_x = params[f"level_{k}"], x
      theta = hyper_apply_modulated(level_params, level_x, specs[k - 1].targets, theta)
    return llp_apply(frozen, obs, llp_obs_norm, theta)

  def init_obs_stats(frozen):
    return jax.tree.map(jnp.array, frozen["obs_stats"])

  return Policy(init, apply, init_obs_stats)


# Width -------------------------------------------------------------------------------------------

def stack_llps(llps: Sequence[dict]) -> dict:
  """LLPs ``[{'actor', 'obs_stats'}, ...]`` of one architecture -> one tree, LLP axis first."""
  return jax.tree.map(lambda *xs: jnp.stack(xs), *llps)


def pool_stats(stats: RunningStats) -> RunningStats:
  """Statistics of the union of the samples behind ``stats`` (leading axis: the LLPs)."""
  total = stats.count.sum(0)
  n = stats.count.shape[0]
  weight = jnp.where(total > 0, stats.count / jnp.maximum(total, 1e-12), 1.0 / n)
  mean = jnp.einsum("n,n...->...", weight, stats.mean)
  var = jnp.einsum("n,n...->...", weight, stats.var + jnp.square(stats.mean - mean))
  return RunningStats(mean, var, total)


def _architecture(llp_cfg) -> tuple:
  return tuple(llp_cfg.actor_hidden), llp_cfg.layer_norm, llp_cfg.obs_norm


def make_mixture_policy(cfg, llp_cfgs, obs_size: int, action_size: int, num_llps: int) -> Policy:
  """An HLP that modulates each of ``num_llps`` frozen LLPs and mixes their actions softly.

  Args:
    cfg: the transfer config (``hyper_hidden``, ``modulation``, ``modulate_layers``, ...).
    llp_cfgs: the LLPs' configs, one per LLP, or one config shared by all.
    action_size: checked against each LLP's output layer.

  Returns:
    A Policy over ``frozen = {'llps': list or stacked tree}`` (module docstring) whose trainable
    params are ``{'trunk', 'heads', 'mix'}``: ``mix`` is the mixture head ``(width, num_llps)``;
    ``heads`` is, when the LLPs share one architecture, ``{layer: {'kernel': (num_llps, width,
    size), 'bias': (num_llps, size)}}`` (stacked), else a list of per-LLP head dicts.
  """
  if num_llps < 1:
    raise ValueError(f"num_llps must be positive, got {num_llps}")
  if not isinstance(llp_cfgs, (list, tuple)):
    llp_cfgs = [llp_cfgs] * num_llps
  if len(llp_cfgs) != num_llps:
    raise ValueError(f"{len(llp_cfgs)} LLP config(s) for num_llps={num_llps}")
  shared = len({_architecture(c) for c in llp_cfgs}) == 1
  targets = [_llp_targets(cfg, c, obs_size) for c in llp_cfgs]
  obs_norms = [c.obs_norm for c in llp_cfgs]
  width = cfg.hyper_hidden[-1] if cfg.hyper_hidden else obs_size

  def llps_of(frozen):
    """The frozen LLPs as given, after checking their number and action size."""
    llps = frozen["llps"]
    if isinstance(llps, (list, tuple)):
      count, out_sizes = len(llps), {llp["actor"]["out"]["kernel"].shape[-1] for llp in llps}
    elif not shared:
      raise ValueError("stacked frozen['llps'] need LLPs of one architecture; pass a list")
    else:
      count = llps["actor"]["out"]["kernel"].shape[0]
      out_sizes = {llps["actor"]["out"]["kernel"].shape[-1]}
    if count != num_llps:
      raise ValueError(f"frozen['llps'] holds {count} LLP(s), expected num_llps={num_llps}")
    if out_sizes != {action_size}:
      raise ValueError(f"the LLPs give {sorted(out_sizes)}-dim actions, the task takes "
                       f"{action_size}")
    return llps

  def init(key, frozen):
    llps_of(frozen)
    key_trunk, key_heads = jax.random.split(key)
    trunk = networks.hyper_init(key_trunk, obs_size, cfg.hyper_hidden, cfg.layer_norm,
                                {})["trunk"]
    keys = jax.random.split(key_heads, num_llps)
    if shared:
      heads = jax.vmap(lambda k: _init_heads(k, width, targets[0]))(keys)
    else:
      heads = [_init_heads(k, width, t) for k, t in zip(keys, targets)]
    mix = {"kernel": jnp.zeros((width, num_llps), jnp.float32),
           "bias": jnp.zeros((num_llps,), jnp.float32)}   # equal logits: a uniform mixture
    return {"trunk": trunk, "heads": heads, "mix": mix}

  def llp_action(llp, heads, z, obs, i):
    """pi_i(s; theta_pi_i, mu_i(s)) (eq. 3), on the LLP's own normalised observation."""
    llp_obs = normalize(llp["obs_stats"] if obs_norms[i] else None, obs)
    return networks.actor_apply(llp["actor"], llp_obs, _thetas(heads, z, targets[i]))

  def apply(params, frozen, obs, obs_stats):
    """``a = sum_i w_i(s) pi_i(s; theta_pi_i, mu_i(s))``, ``w = softmax(z W_mix + b_mix)``."""
    llps = llps_of(frozen)
    z = networks.mlp_hidden(params["trunk"], normalize(obs_stats, obs))
    weights = jax.nn.softmax(z @ params["mix"]["kernel"] + params["mix"]["bias"], axis=-1)
    heads = params["heads"]
    if isinstance(llps, (list, tuple)):
      head_of = ((lambda i: heads[i]) if not shared
                 else (lambda i: jax.tree.map(lambda x: x[i], heads)))
      actions = jnp.stack([llp_action(llp, head_of(i), z, obs, i) for i, llp in enumerate(llps)],
                          axis=-2)
    else:   # one architecture, stacked: every LLP in one vmapped pass
      actions = jax.vmap(lambda llp, h: llp_action(llp, h, z, obs, 0), out_axes=-2)(llps, heads)
    return jnp.sum(weights[..., None] * actions, axis=-2)

  def init_obs_stats(frozen):
    llps = llps_of(frozen)
    if isinstance(llps, (list, tuple)):
      return pool_stats(stack_llps([llp["obs_stats"] for llp in llps]))
    return pool_stats(llps["obs_stats"])

  return Policy(init, apply, init_obs_stats)
