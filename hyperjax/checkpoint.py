"""Orbax checkpoints of parameter trees, and loading a pretrained LLP for transfer."""

from __future__ import annotations

import json
import os
import warnings

import jax
import numpy as np


def _checkpointer():
  import orbax.checkpoint as ocp
  return ocp.PyTreeCheckpointer()


def save_tree(path: str, tree) -> None:
  """Saves a pytree of arrays (as host numpy arrays) to the orbax directory ``path``."""
  tree = jax.tree.map(lambda x: np.asarray(jax.device_get(x)), tree)
  _checkpointer().save(os.path.abspath(path), tree)


def load_tree(path: str):
  """Restores a pytree saved by ``save_tree``; ValueError (one line) if missing or corrupt."""
  path = os.path.abspath(path)
  if not os.path.isdir(path):
    raise ValueError(f"checkpoint directory {path} does not exist")
  try:
    with warnings.catch_warnings():
      warnings.simplefilter("ignore")
      tree = _checkpointer().restore(path)
  except Exception as e:  # orbax raises many kinds; the user needs one line
    raise ValueError(f"checkpoint {path} cannot be read ({type(e).__name__})") from None
  return jax.tree.map(np.asarray, tree)


def load_llp(run_dir: str):
  """The LLP of a pretrain run: ``(config, frozen)`` with ``frozen = {'actor', 'obs_stats'}``
  stacked over the run's seeds (leading axis)."""
  from hyperjax.config import Config
  from hyperjax.normalize import RunningStats
  cfg_path = os.path.join(run_dir, "config.json")
  if not os.path.isfile(cfg_path):
    raise ValueError(f"{run_dir} is not a pretrain run directory (no config.json); run "
                     f"`make pretrain` first or pass LLP=<run dir>")
  try:
    with open(cfg_path) as f:
      meta = json.load(f)
    cfg = Config.from_dict(meta["config"])
  except (ValueError, KeyError, TypeError) as e:
    raise ValueError(f"{cfg_path} is not a valid run config: {e}") from None
  tree = load_tree(os.path.join(run_dir, "llp"))
  try:
    stats = tree["obs_stats"]
    frozen = {"actor": tree["actor"],
              "obs_stats": RunningStats(stats["mean"], stats["var"], stats["count"])}
  except (KeyError, TypeError):
    raise ValueError(f"{run_dir}/llp does not hold an LLP (actor and obs_stats)") from None
  return cfg, frozen


def llp_tree(learner) -> dict:
  """What ``llp/`` holds: the actor params and the observation statistics."""
  s = learner.obs_stats
  return {"actor": learner.policy,
          "obs_stats": {"mean": s.mean, "var": s.var, "count": s.count}}
