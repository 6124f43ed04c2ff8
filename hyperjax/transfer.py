"""Policies for transfer, on top of the one trainer (``hyperjax.train``):

- ``hlp``: the paper's method. The HLP mu(s; theta_mu) is a hypernetwork whose action is the set of
  modulation parameters of the frozen LLP's hidden layers (default: a Hadamard product with each
  hidden representation, eq. 3); the env action is ``pi(s; theta_pi, mu(s))``. Only theta_mu is
  trained (eq. 4); the LLP's parameters and observation statistics are ``frozen`` inputs, in no
  optimizer, and the policy gradient flows back through them.
- ``finetune``: DDPG on the target task with the actor initialised from the LLP (the baseline).
- ``scratch``: the same DDPG from a random actor.
- ``zeroshot``: the frozen LLP, evaluated only.
Exploration noise is added to the *env* action for every method (``train.chunk``).
``actor_anchor`` > 0 adds a behaviour-cloning term to the hlp's and finetune's actor loss that
keeps their env action near the frozen LLP's own (``ddpg.make_losses``; ``Policy.anchor``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hyperjax import networks
from hyperjax.ddpg import Policy, make_actor_policy
from hyperjax.modulation import get_modulation
from hyperjax.normalize import normalize


def modulation_targets(cfg, llp_cfg, obs_size: int) -> dict:
  """``{layer: (variant, fan_in, fan_out)}`` of the LLP hidden layers the HLP modulates."""
  variant = get_modulation(cfg.modulation, cfg.lora_rank)
  sizes, fan_in = [], obs_size
  for width in llp_cfg.actor_hidden:
    sizes.append((fan_in, width))
    fan_in = width
  layers = cfg.modulate_layers or tuple(range(len(sizes)))
  for i in layers:
    if not 0 <= i < len(sizes):
      raise ValueError(f"modulate_layers has {i}, but the LLP has hidden layers 0..{len(sizes) - 1}")
  return {i: (variant, *sizes[i]) for i in layers}


def llp_apply(frozen, obs, obs_norm: bool, theta=None):
  """The frozen LLP's env action on ``obs``, normalised with its own statistics when it was
  trained with ``obs_norm``, and modulated by ``theta`` (None: the LLP as pretrained)."""
  stats = frozen["obs_stats"] if obs_norm else None
  return networks.actor_apply(frozen["actor"], normalize(stats, obs), theta)


def make_hlp_policy(cfg, llp_cfg, obs_size: int) -> Policy:
  """The HLP over the frozen LLP in ``frozen = {'actor', 'obs_stats'}``."""
  targets = modulation_targets(cfg, llp_cfg, obs_size)
  llp_obs_norm = llp_cfg.obs_norm

  def init(key, frozen):
    return networks.hyper_init(key, obs_size, cfg.hyper_hidden, cfg.layer_norm, targets)

  def apply(params, frozen, obs, obs_stats):
    theta = networks.hyper_apply(params, normalize(obs_stats, obs), targets)
    return llp_apply(frozen, obs, llp_obs_norm, theta)

  def init_obs_stats(frozen):
    return jax.tree.map(jnp.array, frozen["obs_stats"])

  return Policy(init, apply, init_obs_stats)


def make_policy(cfg, llp_cfg, obs_size: int, action_size: int, num_llps: int = 1) -> Policy:
  """The policy of ``cfg.method`` (see module docstring). Finetune/zeroshot keep the LLP's net;
  ``hlp`` with ``levels > 2`` is a cascade, ``mixture`` softly indexes ``num_llps`` LLPs
  (``hyperjax.hierarchy``)."""
  from hyperjax import hierarchy
  def llp_action(frozen, obs):   # what hlp and finetune start from: the actor_anchor's target
    return llp_apply(frozen, obs, llp_cfg.obs_norm)

  if cfg.method == "hlp" and cfg.levels > 2:
    return hierarchy.make_cascade_policy(cfg, llp_cfg, obs_size, cfg.levels)._replace(
        anchor=llp_action)
  if cfg.method == "hlp":
    return make_hlp_policy(cfg, llp_cfg, obs_size)._replace(anchor=llp_action)
  if cfg.method == "mixture":
    return hierarchy.make_mixture_policy(cfg, llp_cfg, obs_size, action_size, num_llps)
  if cfg.method == "scratch":
    return make_actor_policy(obs_size, action_size, cfg.actor_hidden, cfg.layer_norm)
  if cfg.method == "finetune":
    return make_actor_policy(obs_size, action_size, llp_cfg.actor_hidden, llp_cfg.layer_norm,
                             from_llp=True)._replace(anchor=llp_action)
  if cfg.method == "zeroshot":
    base = make_actor_policy(obs_size, action_size, llp_cfg.actor_hidden, llp_cfg.layer_norm,
                             from_llp=True)
    return base._replace(init=lambda key, frozen: jax.tree.map(jnp.array, frozen["actor"]),
                         trainable=False)
  raise ValueError(f"unknown method {cfg.method!r}")


def llp_index(seed: int, num_llps: int) -> int:
  """Which of a pretrain run's LLP seeds a transfer run with seed ``seed`` starts from: seed
  mod the number of LLP seeds, so that ``--seed 1 --seeds 1`` continues ``--seeds 1`` on the
  next LLP seed, as ``--seeds 2`` would."""
  return int(seed) % int(num_llps)


def check_llp_fits(llp_cfg, frozen, obs_size: int, action_size: int) -> None:
  """One-line ValueError when the LLP checkpoint cannot act in this env."""
  layers = frozen["actor"]["hidden"]
  got_obs = layers[0]["kernel"].shape[-2]
  got_act = frozen["actor"]["out"]["kernel"].shape[-1]
  if got_obs != obs_size or got_act != action_size:
    raise ValueError(f"the LLP checkpoint takes {got_obs}-dim observations and gives {got_act}-dim "
                     f"actions, but this task has {obs_size} and {action_size} (env "
                     f"{llp_cfg.env!r}, contact_forces={llp_cfg.contact_forces})")
