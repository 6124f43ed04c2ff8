"""Spreading the flat batch of runs (seeds x directions) over devices: data parallelism over runs.

The runs of a batch never talk to each other, so the batch axis is the one axis to shard: each
device holds and steps B / n_devices whole runs (their envs, buffers, networks) and the compiled
program has no collectives (tests/test_sharding.py). The recipe::

  mesh = make_mesh()
  keys, hps, frozen = shard_batch((keys, hps, frozen), mesh, in_axes=(0, 0, 0))
  train = sharded_jit(trainer.train, mesh, in_axes=(0, 0, 0))
  state, metrics = train(keys, hps, frozen)   # every output split along the batch axis

Why ``sharded_jit`` and not a plain ``jax.jit(jax.vmap(fn))`` on sharded inputs: the partitioner
does carry the inputs' batch sharding to everything computed from them (params, envs, metrics),
but values made inside the program that do not depend on a batched input come out replicated:
in ``init`` the zeroed replay buffer, Adam moments and biases (every run's buffer on every
device), in ``train`` the step counters. Stating ``out_shardings`` keeps the whole state split,
so it stays in place (and donation works shard by shard) from one call to the next.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

BATCH_AXIS = "batch"


def make_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
  """A 1-D mesh named ``"batch"`` over ``devices`` (default ``jax.devices()``: every local device
  in a single process; every device of every process after ``maybe_initialize_distributed``)."""
  devices = jax.devices() if devices is None else list(devices)
  return Mesh(np.asarray(devices), (BATCH_AXIS,))


def batch_sharding(mesh: Mesh) -> NamedSharding:
  """Leading (batch) axis split over the mesh, the other axes whole on each device."""
  return NamedSharding(mesh, PartitionSpec(BATCH_AXIS))


def replicated(mesh: Mesh) -> NamedSharding:
  """A full copy on every device (shared inputs: a frozen tree given to vmap with in_axes None)."""
  return NamedSharding(mesh, PartitionSpec())


def check_batch_size(batch_size: int, mesh: Mesh) -> None:
  """Raises a one-line ValueError when ``batch_size`` runs do not split evenly over the mesh."""
  n = mesh.size
  if batch_size % n:
    raise ValueError(f"a batch of {batch_size} run(s) (seeds x directions) does not split evenly "
                     f"over {n} devices: use a multiple of {n} runs, e.g. --seeds {n}, or fewer "
                     f"devices")


def shard_batch(tree, mesh: Mesh, in_axes: Any = 0):
  """Puts ``tree`` on the mesh: leaves with a batch axis split along it, shared leaves replicated.

  Args:
    tree: any pytree of arrays, e.g. ``(keys, hparams, frozen)``.
    in_axes: as ``jax.vmap``'s, a prefix of ``tree``: ``0`` where the leaves' leading axis is the
      batch axis, ``None`` for shared leaves (a frozen tree common to every run). Default: all 0.

  Returns:
    The same tree of ``jax.Array`` committed to ``batch_sharding(mesh)`` or ``replicated(mesh)``.

  Raises:
    ValueError: the batch does not split evenly over the devices, batched leaves disagree on its
      size or have no leading axis, or an axis other than 0 / None is asked for.
  """
  def axes_of(axis, sub):
    if axis not in (0, None):
      raise ValueError(f"shard_batch splits the leading axis only (in_axes 0 or None), got {axis}")
    return jax.tree.map(lambda _: "shared" if axis is None else "batched", sub)

  # One "batched"/"shared" tag per leaf, from the vmap-style prefix.
  tags = jax.tree.map(axes_of, in_axes, tree, is_leaf=lambda x: x is None)
  sizes = set()
  for leaf, tag in zip(jax.tree.leaves(tree), jax.tree.leaves(tags)):
    if tag == "batched":
      if np.ndim(leaf) == 0:
        raise ValueError("a leaf marked batched (in_axes 0) is a scalar: it has no batch axis")
      sizes.add(np.shape(leaf)[0])
  if len(sizes) > 1:
    raise ValueError(f"batched leaves disagree on the batch size: {sorted(sizes)}")
  if sizes:
    check_batch_size(sizes.pop(), mesh)
  shardings = {"batched": batch_sharding(mesh), "shared": replicated(mesh)}
  return jax.tree.map(lambda leaf, tag: _put(leaf, shardings[tag]), tree, tags)


def _put(leaf, sharding: NamedSharding) -> jax.Array:
  if sharding.is_fully_addressable:
    return jax.device_put(leaf, sharding)
  # Several processes: each holds the whole batch and fills in its own devices' slices.
  host = np.asarray(leaf)
  return jax.make_array_from_callback(host.shape, sharding, lambda index: host[index])


def sharded_jit(fn: Callable, mesh: Mesh, in_axes: Any = 0,
                donate_argnums: int | Sequence[int] = ()):
  """``jax.jit(jax.vmap(fn, in_axes))`` with the batch sharding stated for inputs and outputs.

  Arguments with in_axes 0 are split along the batch axis, those with None replicated; every
  output (vmap puts the batch axis first) is split along the batch axis, so each device runs its
  B / n_devices runs and the state stays where it is from one call to the next (donation works
  shard by shard). Uncommitted inputs (host arrays, fresh ``jnp`` arrays) are placed by jit
  itself, but an uneven batch then fails with XLA's message: ``shard_batch`` them first.
  ``in_axes`` must be a tuple with one entry per positional argument, or a single 0 / None.
  """
  def sharding_of(axis):
    return replicated(mesh) if axis is None else batch_sharding(mesh)

  if isinstance(in_axes, (tuple, list)):
    in_shardings = tuple(jax.tree.map(sharding_of, a, is_leaf=lambda x: x is None)
                         for a in in_axes)
  else:
    in_shardings = sharding_of(in_axes)
  return jax.jit(jax.vmap(fn, in_axes=in_axes), in_shardings=in_shardings,
                 out_shardings=batch_sharding(mesh), donate_argnums=donate_argnums)


def _env_int(name: str, default: int = 0) -> int:
  try:
    return int(os.environ.get(name, default))
  except ValueError:
    return default


def maybe_initialize_distributed() -> bool:
  """Joins a multi-process JAX job when the launcher says there is one; otherwise does nothing.

  ``jax.distributed.initialize()`` is called only for these launchers (the multi-host cases that
  JAX auto-detects, restricted to jobs of more than one process, so that a single process under
  SLURM or mpirun is left alone):

  - explicit: ``JAX_COORDINATOR_ADDRESS`` (host:port of process 0) with ``JAX_NUM_PROCESSES`` and
    ``JAX_PROCESS_ID`` (the latter two are read here and passed on);
  - SLURM: inside ``srun`` (``SLURM_JOB_ID``, ``SLURM_STEP_NODELIST``, ``SLURM_PROCID``, ...) with
    ``SLURM_NTASKS`` > 1;
  - Open MPI: ``mpirun`` (``OMPI_MCA_orte_hnp_uri``) with ``OMPI_COMM_WORLD_SIZE`` > 1.

  Cloud TPU pods and Kubernetes are not guessed at (their markers are present in single-process
  jobs too): set the ``JAX_*`` variables there. Call it before anything touches a device. Every
  process must then build the same batch (same seeds and directions): ``make_mesh()`` spans all
  processes' devices and ``shard_batch`` keeps on each process the runs of its own devices.
  Outputs then span processes: gather them with ``jax.experimental.multihost_utils
  .process_allgather`` before ``jax.device_get``.

  Returns:
    Whether this process is part of an initialised multi-process job.
  """
  if jax.distributed.is_initialized():
    return True
  if os.environ.get("JAX_COORDINATOR_ADDRESS"):
    num = os.environ.get("JAX_NUM_PROCESSES")
    pid = os.environ.get("JAX_PROCESS_ID")
    jax.distributed.initialize(num_processes=None if num is None else int(num),
                               process_id=None if pid is None else int(pid))
    return True
  slurm = all(v in os.environ for v in ("SLURM_JOB_ID", "SLURM_STEP_NODELIST", "SLURM_NTASKS",
                                        "SLURM_PROCID", "SLURM_LOCALID"))
  mpi = "OMPI_MCA_orte_hnp_uri" in os.environ
  if (slurm and _env_int("SLURM_NTASKS") > 1) or (mpi and _env_int("OMPI_COMM_WORLD_SIZE") > 1):
    jax.distributed.initialize()
    return True
  return False
