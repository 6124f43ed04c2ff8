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
  """Saves a pytree of arrays (as host numpy arrays) to the orbax directory ``path``, replacing
  what is there: written as ``path.tmp`` and renamed when complete, so a kill mid-write leaves
  the old ``path`` (or none), never a torn one, and a resumed run can write it again."""
  import shutil
  path = os.path.abspath(path)
  tmp = path + ".tmp"
  shutil.rmtree(tmp, ignore_errors=True)
  tree = jax.tree.map(lambda x: np.asarray(jax.device_get(x)), tree)
  _checkpointer().save(tmp, tree)
  shutil.rmtree(path, ignore_errors=True)
  os.replace(tmp, path)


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


# Whole training state (resume) -------------------------------------------------------------------
# ``ckpt_dir/chunk-000005/`` holds the flattened state (orbax) and ``progress.json``. It is written
# as ``chunk-000005.tmp`` and renamed when complete, so a kill mid-write leaves the previous
# checkpoint as the newest complete one; only the newest two are kept.

def save_state(ckpt_dir: str, chunks_done: int, state, progress: dict) -> str:
  import shutil
  os.makedirs(ckpt_dir, exist_ok=True)
  final = os.path.join(ckpt_dir, f"chunk-{chunks_done:06d}")
  tmp = final + ".tmp"
  shutil.rmtree(tmp, ignore_errors=True)
  os.makedirs(tmp)
  leaves = jax.tree.leaves(state)
  # Orbax refuses zero-size arrays (MJX data has some, e.g. with no constraints); their content
  # is their shape, which the template gives back on load.
  save_tree(os.path.join(tmp, "state"), {f"{i:05d}": leaf for i, leaf in enumerate(leaves)
                                         if leaf.size > 0})
  with open(os.path.join(tmp, "progress.json"), "w") as f:
    json.dump(dict(progress, num_leaves=len(leaves)), f)
    f.flush()
    os.fsync(f.fileno())
  shutil.rmtree(final, ignore_errors=True)
  os.replace(tmp, final)
  for old in sorted(_complete(ckpt_dir))[:-2]:
    shutil.rmtree(os.path.join(ckpt_dir, old), ignore_errors=True)
  return final


def _complete(ckpt_dir: str) -> list[str]:
  if not os.path.isdir(ckpt_dir):
    return []
  return [d for d in os.listdir(ckpt_dir) if d.startswith("chunk-") and not d.endswith(".tmp")
          and os.path.isfile(os.path.join(ckpt_dir, d, "progress.json"))]


def latest_state(ckpt_dir: str) -> str | None:
  """The newest complete checkpoint directory in ``ckpt_dir``, or None."""
  done = sorted(_complete(ckpt_dir))
  return os.path.join(ckpt_dir, done[-1]) if done else None


def _size(leaf) -> int:
  return int(np.prod(leaf.shape))


def load_state(path: str, template):
  """Restores a state saved by ``save_state`` into the structure of ``template``."""
  import jax.numpy as jnp
  with open(os.path.join(path, "progress.json")) as f:
    progress = json.load(f)
  flat = load_tree(os.path.join(path, "state"))
  leaves, treedef = jax.tree.flatten(template)
  expected = sum(1 for leaf in leaves if _size(leaf) > 0)
  if len(flat) != expected or progress.get("num_leaves") != len(leaves):
    raise ValueError(f"checkpoint {path} does not match this run's state ({len(flat)} arrays, "
                     f"expected {expected})")
  restored = []
  for i, leaf in enumerate(leaves):
    if _size(leaf) == 0:
      restored.append(jnp.zeros(leaf.shape, leaf.dtype))
      continue
    value = flat[f"{i:05d}"]
    if tuple(value.shape) != tuple(leaf.shape):
      raise ValueError(f"checkpoint {path}: array {i} has shape {value.shape}, expected {leaf.shape}")
    restored.append(jnp.asarray(value, dtype=leaf.dtype))
  return jax.tree.unflatten(treedef, restored), progress
