"""Traced programs kept on disk, so that a repeated run skips tracing as well as compiling.

JAX's persistent compilation cache skips XLA's compile, not the tracing and lowering before it
(7.6-8.2 s of a warm start of the fast preset on an H100, 17.8-21.9 s on an H200, inside a
120 s goal). Here each program is exported (``jax.export``) on its flattened inputs and the bytes
stored under a key of everything its trace depends on; a later run with the same key
deserializes the bytes and lowers the exported call (a fraction of a second) instead of tracing.

Only for programs whose env and policy follow from the config alone (pretraining): the key
holds the config (less its ``seed``, which reaches the program only through the PRNG keys), the
inputs' shapes and dtypes, the program's name, every source file of hyperjax, the versions of
jax, jaxlib and the simulation and learning packages, the backend and device, and the jax
settings that change a trace. Exporting needs the ``flatbuffers`` package; without it, or
where a program cannot be exported, the run traces as before and says so once. The files are
pickles: point the cache only at a folder of your own.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import os
import pickle
import tempfile

import jax

FORMAT = 1
PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax", "optax", "chex")
JAX_SETTINGS = ("jax_enable_x64", "jax_default_matmul_precision", "jax_threefry_partitionable",
                "jax_default_prng_impl")
_SOURCES = os.path.dirname(os.path.abspath(__file__))


@functools.lru_cache(maxsize=None)   # once per process: the sources do not change under it
def _code_digest() -> str:
  h = hashlib.sha256()
  for root, dirs, files in os.walk(_SOURCES):
    dirs.sort()
    for name in sorted(files):
      if name.endswith(".py"):
        path = os.path.join(root, name)
        h.update(os.path.relpath(path, _SOURCES).encode())
        with open(path, "rb") as f:
          h.update(f.read())
  return h.hexdigest()


def _version(package: str) -> str:
  try:
    return importlib.metadata.version(package)
  except importlib.metadata.PackageNotFoundError:
    return "-"


def key(cfg, name: str, args) -> str:
  """The cache key of program ``name`` of ``cfg`` whose batch is given by ``args`` (arrays or
  ShapeDtypeStructs of plain trees: their tree is part of the key as printed): a hex digest."""
  config = {k: v for k, v in cfg.to_dict().items() if k != "seed"}
  leaves, treedef = jax.tree.flatten(args)
  device = jax.devices()[0]
  parts = dict(
      format=FORMAT, name=name, config=config, inputs=str(treedef),
      avals=[(tuple(x.shape), str(x.dtype)) for x in leaves],
      code=_code_digest(), versions={p: _version(p) for p in PACKAGES},
      backend=jax.default_backend(), device=device.device_kind, devices=jax.device_count(),
      settings={s: str(getattr(jax.config, s, None)) for s in JAX_SETTINGS},
      xla_flags=os.environ.get("XLA_FLAGS", ""))
  return hashlib.sha256(json.dumps(parts, sort_keys=True, default=repr).encode()).hexdigest()


class FlatProgram:
  """A compiled program of flattened inputs, called with the original trees: what a
  ``jax.stages.Compiled`` of the traced function would be (``memory_analysis`` and ``as_text``
  are the inner one's)."""

  def __init__(self, compiled, in_tree, out_tree):
    self.compiled, self.in_tree, self.out_tree = compiled, in_tree, out_tree

  def __call__(self, *args):
    leaves, treedef = jax.tree.flatten(args)
    if treedef != self.in_tree:
      raise TypeError(f"called with inputs of structure {treedef}, compiled for {self.in_tree}")
    return jax.tree.unflatten(self.out_tree, self.compiled(*leaves))

  def memory_analysis(self):
    return self.compiled.memory_analysis()

  def as_text(self):
    return self.compiled.as_text()


class Lowered:
  """An exported program lowered for its flattened inputs; ``compile`` gives a FlatProgram."""

  def __init__(self, lowered, in_tree, out_tree):
    self.lowered, self.in_tree, self.out_tree = lowered, in_tree, out_tree

  def compile(self, **kwargs):
    return FlatProgram(self.lowered.compile(**kwargs), self.in_tree, self.out_tree)


class Cache:
  """A folder of exported programs. ``lower(cfg, name, fn, args, donate, key_args)`` gives a
  ``Lowered`` of ``fn(*args)`` (``donate``: the argument positions to donate) and whether it came
  from the folder; ``out_shape`` of that Lowered is the tree of its outputs' ShapeDtypeStructs.
  The key is of ``key_args``, never of ``args`` by default: the init's inputs serve every program
  of a batch, since a TrainState's tree cannot be named the same way twice (MJX's static fields
  print with their objects' addresses)."""

  def __init__(self, path: str, log=print):
    self.path = os.path.abspath(os.path.expanduser(path))
    self.log = log
    self.warned = False

  def _warn(self, message: str) -> None:
    if not self.warned:
      self.log(f"[trace-cache] {message}; tracing as without --trace-cache")
      self.warned = True

  def lower(self, cfg, name: str, fn, args, donate=(), *, key_args):
    from jax import export
    leaves, in_tree = jax.tree.flatten(args)
    # The donated arguments' leaves, by position among all the leaves.
    starts = [0]
    for a in args:
      starts.append(starts[-1] + len(jax.tree.leaves(a)))
    flat_donate = tuple(i for d in donate for i in range(starts[d], starts[d + 1]))
    digest = key(cfg, name, key_args)
    path = os.path.join(self.path, f"{name}-{digest}")
    loaded = self._load(path)
    hit = loaded is not None
    if hit:
      exported, out_tree = loaded
    else:
      out_tree = []

      def flat(*xs):
        out, tree = jax.tree.flatten(fn(*jax.tree.unflatten(in_tree, xs)))
        out_tree.append(tree)
        return out

      try:
        exported = export.export(jax.jit(flat, donate_argnums=flat_donate))(*leaves)
        blob = exported.serialize()
      except Exception as e:   # no flatbuffers, or a custom call export will not take
        self._warn(f"{name} not exported ({type(e).__name__}: {str(e).splitlines()[0][:160]})")
        return None, False
      out_tree = out_tree[0]
      self._store(path, blob, out_tree)
    lowered = jax.jit(exported.call, donate_argnums=flat_donate).lower(*leaves)
    result = Lowered(lowered, in_tree, out_tree)
    result.out_shape = jax.tree.unflatten(
        out_tree, [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in exported.out_avals])
    return result, hit

  def _load(self, path):
    from jax import export
    if not os.path.isfile(path):
      return None
    try:
      with open(path, "rb") as f:
        blob, out_tree = pickle.load(f)
      return export.deserialize(bytearray(blob)), out_tree
    except Exception as e:   # a partial or foreign file: trace again, and replace it
      self.log(f"[trace-cache] {path} unreadable ({type(e).__name__}); tracing it again")
      return None

  def _store(self, path, blob, out_tree) -> None:
    tmp = None
    try:
      os.makedirs(self.path, exist_ok=True)
      fd, tmp = tempfile.mkstemp(dir=self.path, prefix=".tmp-")
      with os.fdopen(fd, "wb") as f:
        pickle.dump((bytes(blob), out_tree), f)
      os.replace(tmp, path)   # whole or not at all: a reader never sees half a file
    except OSError as e:   # a full disk, say: this run goes on, traced; the next traces again
      if tmp is not None and os.path.exists(tmp):
        os.unlink(tmp)
      self.log(f"[trace-cache] could not store {os.path.basename(path)} ({e.strerror or e})")
