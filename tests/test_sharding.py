"""Seeds sharded over devices: 4 seeds on 4 (forced host) CPU devices give the results of the
same 4 seeds vmapped on one device, each device holding one seed, with no collectives compiled;
plain ``jit(vmap)`` keeps the inputs' batch sharding on what it computes from them but not on
constants (why ``sharded_jit`` states it); a batch of 3 is a one-line error; the distributed
runtime starts only under a multi-process launcher.

The device count is fixed when JAX initialises, and this process has JAX up already, so the
check runs in a subprocess with ``--xla_force_host_platform_device_count=4``. The two programs
are compiled differently, so results agree to within tests/test_train.py's tolerances."""

import json
import os
import re
import subprocess
import sys

import jax
import numpy as np

from hyperjax import sharding

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
N_DEVICES = 4

SCRIPT = r"""
import concurrent.futures, json, re, time
t0 = time.perf_counter()
import jax
import jax.numpy as jnp
import numpy as np
from hyperjax import sharding
from hyperjax.config import make_config
from hyperjax.ddpg import make_actor_policy
from hyperjax.envs import make_env
from hyperjax.runner import stack_hparams
from hyperjax.train import make_train

cfg = make_config("smoke", env="point", steps=6_400)   # warm-up + one chunk
env = make_env("point", cfg.direction, cfg.episode_length)
policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                           cfg.layer_norm)
trainer = make_train(cfg, env, policy)
keys = jnp.stack([jax.random.PRNGKey(s) for s in range(4)])
hps = stack_hparams([cfg.hparams()] * 4)
distributed = sharding.maybe_initialize_distributed()   # no launcher: a no-op
mesh = sharding.make_mesh()
in_axes = (0, 0, None)
args = sharding.shard_batch((keys, hps, {}), mesh, in_axes=in_axes)

# Compiling is most of the cost: both programs at once (XLA compiles outside the GIL).
one_device = jax.jit(jax.vmap(trainer.train, in_axes=in_axes))
sharded = sharding.sharded_jit(trainer.train, mesh, in_axes=in_axes)
with concurrent.futures.ThreadPoolExecutor(2) as pool:
  futures = [pool.submit(lambda: one_device.lower(keys, hps, {}).compile()),
             pool.submit(lambda: sharded.lower(*args).compile())]
  one_device_c, sharded_c = [f.result() for f in futures]
t_compiled = time.perf_counter()
state_a, metrics_a = one_device_c(keys, hps, {})
state_b, metrics_b = sharded_c(*args)
jax.block_until_ready((state_a, state_b))
t_ran = time.perf_counter()
hlo = sharded_c.as_text()

def shards(x):
  return [list(s.data.shape) for s in x.addressable_shards]

def is_batch_sharded(x):
  return x.sharding.is_equivalent_to(sharding.batch_sharding(mesh), x.ndim)

# Plain jit(vmap) on sharded inputs (the cheap init program): what is computed from the batched
# inputs keeps their sharding (GSPMD/Shardy propagation); constants (zeroed buffer, Adam moments,
# biases) come out replicated, a full copy of every run's buffer on every device.
plain_init = jax.jit(jax.vmap(trainer.init, in_axes=in_axes))(*args)
init_kernels = [x for p, x in jax.tree_util.tree_leaves_with_path(plain_init.learner.policy)
                if "kernel" in jax.tree_util.keystr(p)]

try:
  sharding.shard_batch((keys[:3], jax.tree.map(lambda x: x[:3], hps), {}), mesh, in_axes=in_axes)
  error = None
except ValueError as e:
  error = str(e)
shared = sharding.shard_batch({"w": np.ones((3, 5))}, mesh, in_axes=None)["w"]

print("RESULT " + json.dumps(dict(
    n_devices=len(jax.devices()), distributed=distributed,
    return_a=np.asarray(metrics_a["final"]["eval_return"]).tolist(),
    return_b=np.asarray(metrics_b["final"]["eval_return"]).tolist(),
    return_b_sharded=is_batch_sharded(metrics_b["final"]["eval_return"]),
    policy_a=[np.asarray(x).tolist() for x in jax.tree.leaves(state_a.learner.policy)],
    policy_b=[np.asarray(x).tolist() for x in jax.tree.leaves(state_b.learner.policy)],
    policy_b_sharded=[is_batch_sharded(x) for x in jax.tree.leaves(state_b.learner.policy)],
    policy_b_shards=[shards(x) for x in jax.tree.leaves(state_b.learner.policy)],
    policy_b_leaf_shapes=[list(x.shape) for x in jax.tree.leaves(state_b.learner.policy)],
    state_b_all_sharded=all(is_batch_sharded(x) for x in jax.tree.leaves(state_b)),
    collectives=len(re.findall(r"all-gather|all-reduce|all-to-all|collective-permute|"
                               r"reduce-scatter", hlo)),
    plain_init_kernels_sharded=[is_batch_sharded(x) for x in init_kernels],
    plain_init_buffer_replicated=[x.sharding.is_fully_replicated
                                  for x in jax.tree.leaves(plain_init.buffer.data)],
    shared_shards=shards(shared), shared_replicated=shared.sharding.is_fully_replicated,
    error=error, setup_and_compile_s=t_compiled - t0, run_s=t_ran - t_compiled,
    total_s=time.perf_counter() - t0)))
"""


_LAUNCHER_VARS = ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID", "SLURM_JOB_ID",
                  "SLURM_STEP_NODELIST", "SLURM_NTASKS", "SLURM_PROCID", "SLURM_LOCALID",
                  "OMPI_MCA_orte_hnp_uri", "OMPI_COMM_WORLD_SIZE")


def _env() -> dict:
  """conftest's JAX_PLATFORMS=cpu and fast-compile XLA_FLAGS, plus 4 host devices."""
  env = dict(os.environ, JAX_PLATFORMS="cpu")
  for name in _LAUNCHER_VARS:
    env.pop(name, None)
  env["PYTHONPATH"] = os.pathsep.join(p for p in (REPO, env.get("PYTHONPATH")) if p)
  flags = re.sub(r"--xla_force_host_platform_device_count=\S+", "", env.get("XLA_FLAGS", ""))
  env["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={N_DEVICES}".strip()
  return env


def test_seeds_sharded_over_devices_match_one_device():
  proc = subprocess.run([sys.executable, "-c", SCRIPT], cwd=REPO, env=_env(), capture_output=True,
                        text=True, timeout=300)
  assert proc.returncode == 0, proc.stderr[-4000:]
  line = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")][-1]
  r = json.loads(line[len("RESULT "):])
  assert r["n_devices"] == N_DEVICES and not r["distributed"]

  # Same numbers (tests/test_train.py's tolerances), and the seeds really differ.
  np.testing.assert_allclose(r["return_b"], r["return_a"], rtol=1e-2)
  assert len(set(np.round(r["return_a"], 1))) > 1
  for a, b in zip(r["policy_a"], r["policy_b"]):
    np.testing.assert_allclose(b, a, atol=2e-3)

  # One seed per device, every output split along the batch axis, nothing crossing devices.
  assert all(r["policy_b_sharded"]) and r["return_b_sharded"] and r["state_b_all_sharded"]
  for shards, shape in zip(r["policy_b_shards"], r["policy_b_leaf_shapes"]):
    assert shards == [[1] + shape[1:]] * N_DEVICES
  assert r["collectives"] == 0

  # Plain jit(vmap) on sharded inputs keeps the batch sharding of what it computes from them.
  # Constants (the zeroed buffer) come out replicated with jax 0.10, hence sharded_jit's explicit
  # out_shardings; not asserted, as a later partitioner may well split them too.
  assert r["plain_init_kernels_sharded"] and all(r["plain_init_kernels_sharded"])

  # Shared (in_axes None) leaves are replicated whole; an uneven batch is one clear line.
  assert r["shared_replicated"] and r["shared_shards"] == [[3, 5]] * N_DEVICES
  assert r["error"] is not None and "\n" not in r["error"]
  assert "3 run(s)" in r["error"] and "4 devices" in r["error"] and "--seeds 4" in r["error"]


def test_distributed_initialised_only_under_a_multi_process_launcher(monkeypatch):
  calls = []
  monkeypatch.setattr(jax.distributed, "is_initialized", lambda: False)
  monkeypatch.setattr(jax.distributed, "initialize", lambda **kw: calls.append(kw))
  for name in _LAUNCHER_VARS:
    monkeypatch.delenv(name, raising=False)
  assert not sharding.maybe_initialize_distributed()
  slurm = dict(SLURM_JOB_ID="7", SLURM_STEP_NODELIST="node[1-2]", SLURM_NTASKS="1",
               SLURM_PROCID="0", SLURM_LOCALID="0")
  for name, value in slurm.items():
    monkeypatch.setenv(name, value)
  assert not sharding.maybe_initialize_distributed() and not calls   # one SLURM task: left alone
  monkeypatch.setenv("SLURM_NTASKS", "2")
  assert sharding.maybe_initialize_distributed() and calls == [{}]
  for name in slurm:
    monkeypatch.delenv(name)
  monkeypatch.setenv("JAX_COORDINATOR_ADDRESS", "10.0.0.1:1234")
  monkeypatch.setenv("JAX_NUM_PROCESSES", "2")
  monkeypatch.setenv("JAX_PROCESS_ID", "1")
  assert sharding.maybe_initialize_distributed()
  assert calls[-1] == dict(num_processes=2, process_id=1)
