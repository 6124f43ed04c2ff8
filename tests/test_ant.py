"""The MJX Ant: task rewards from measured and hand-set velocities, contact forces, episode ends.

MJX compiles slowly on a CPU (~10-20 s per jitted function), so the module compiles five
functions in all: a vmapped reset and step of the default Ant (every direction in one batch), an
unbatched reset and step of the contact-force Ant, shared through module-scoped fixtures, and one
converged forward pass to check the contact forces against MuJoCo.
"""

import math
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from hyperjax.envs import make_env, task_vector
from hyperjax.envs.ant import AntTask, _ant_xml_path

pytestmark = pytest.mark.filterwarnings("ignore:Brax System:UserWarning")

# One batch: every direction from the same seed (identical physics, so only the task term differs),
# then two more source-task envs from other seeds.
DIRECTIONS = [None, "+x", "-x", "+y", "-y", 45, None, None]
SEEDS = [0, 0, 0, 0, 0, 0, 1, 2]
SAME = slice(0, 6)  # the envs that share a seed
EPISODE_LENGTH = 5
METRIC_KEYS = {"speed", "task_velocity", "x_position", "y_position"}
FUSED_BODIES = [2, 5, 8, 11]  # Ant-v3's jointless upper legs, fused into the torso by Brax
FEET = [4, 7, 10, 13]


# XLA's CPU backend spends most of an MJX compile in LLVM optimisation; these options halve it (the
# compiled code runs a little slower, which a few steps do not notice). Accelerators compile as usual.
FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}


def _jit(fn):
  options = FAST_COMPILE if jax.default_backend() == "cpu" else None
  return jax.jit(fn, compiler_options=options)


def _tasks(directions):
  return jnp.stack([jnp.asarray(task_vector(d)) for d in directions])


def _keys(seeds):
  return jnp.stack([jax.random.PRNGKey(s) for s in seeds])


def _task_term(tasks, velocity_xy):
  """``w * ||v|| + u . v`` in numpy, per row."""
  tasks, velocity_xy = np.asarray(tasks, np.float64), np.asarray(velocity_xy, np.float64)
  return tasks[..., 0] * np.linalg.norm(velocity_xy, axis=-1) + np.sum(
      tasks[..., 1:] * velocity_xy, axis=-1)


def _measured_velocity(before, after, dt):
  return (np.asarray(after.pipeline_state.q[..., :2]) - np.asarray(before.pipeline_state.q[..., :2])
          ) / dt


def _with_root(state, z=None, root_velocity_xy=None):
  """Moves the torso to height z and/or sets qvel to a pure planar root velocity."""
  ps = state.pipeline_state
  if z is not None:
    q = ps.q.at[..., 2].set(z)
    ps = ps.replace(q=q, qpos=q)
  if root_velocity_xy is not None:
    qd = jnp.zeros_like(ps.qd).at[..., :2].set(jnp.asarray(root_velocity_xy, ps.qd.dtype))
    ps = ps.replace(qd=qd, qvel=qd)
  return state.replace(pipeline_state=ps)


@pytest.fixture(scope="module")
def ant():
  env = make_env("ant", episode_length=EPISODE_LENGTH)
  traces = {"reset": 0, "step": 0}

  def reset_fn(key, task):
    traces["reset"] += 1
    return env.reset(key, task)

  def step_fn(state, action):
    traces["step"] += 1
    return env.step(state, action)

  reset = _jit(jax.vmap(reset_fn))
  step = _jit(jax.vmap(step_fn))
  first = reset(_keys(SEEDS), _tasks(DIRECTIONS))
  return SimpleNamespace(env=env, reset=reset, step=step, traces=traces, first=first,
                         dt=float(env.dt), healthy_reward=env.unwrapped._healthy_reward,
                         ctrl_cost_weight=env.unwrapped._ctrl_cost_weight)


@pytest.fixture(scope="module")
def contact_ant():
  env = make_env("ant", direction="-x", contact_forces=True)
  return SimpleNamespace(env=env, reset=_jit(env.reset), step=_jit(env.step),
                         dt=float(env.dt))


def test_construction_is_brax_ant_on_mjx():
  env = make_env("ant", direction="-x", contact_forces=True)
  ant = env.unwrapped
  assert isinstance(ant, AntTask) and ant.backend == "mjx"
  np.testing.assert_array_equal(ant.default_task, [0.0, -1.0, 0.0])
  assert env.episode_length == 1000
  assert ant.observation_size == 111 and env.observation_size == 111
  assert ant.action_size == 8
  assert ant.dt == pytest.approx(0.05)
  assert ant.sys.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
  assert ant.sys.opt.iterations == 1 and ant.sys.opt.ls_iterations == 4
  assert ant.sys.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
  assert AntTask().observation_size == 27
  np.testing.assert_array_equal(AntTask().default_task, [1.0, 0.0, 0.0])


def test_contact_forces_map_onto_the_ant_v3_bodies():
  unfused = mujoco.MjModel.from_xml_path(str(_ant_xml_path()))
  assert unfused.nbody == 14
  index = AntTask(contact_forces=True)._body_index
  np.testing.assert_array_equal(index, [0, 1, 3, 4, 6, 7, 9, 10, 12, 13])
  names = [mujoco.mj_id2name(unfused, mujoco.mjtObj.mjOBJ_BODY, b) for b in FUSED_BODIES]
  assert names == ["front_left_leg", "front_right_leg", "back_leg", "right_back_leg"]


def test_reset_batch(ant):
  first = ant.first
  assert first.obs.shape == (len(DIRECTIONS), 27)
  assert ant.env.observation_size == 27
  np.testing.assert_array_equal(first.info["task"], _tasks(DIRECTIONS))
  assert set(first.metrics) == METRIC_KEYS
  q, qd = np.asarray(first.pipeline_state.q), np.asarray(first.pipeline_state.qd)
  np.testing.assert_array_equal(first.obs, np.concatenate([q[:, 2:], qd], axis=1))
  np.testing.assert_array_equal(first.metrics["x_position"], q[:, 0])
  # Same seed, same state whatever the task; other seeds, other noise.
  np.testing.assert_array_equal(first.obs[SAME], np.tile(first.obs[0], (6, 1)))
  assert not np.allclose(first.obs[6], first.obs[7])
  assert np.all(np.abs(q[:, 2] - 0.55) <= 0.1 + 1e-6)  # Brax's init height plus uniform noise
  assert np.all(np.asarray(first.done) == 0.0)


def test_reward_is_task_velocity_of_the_measured_velocity(ant):
  key = jax.random.PRNGKey(7)
  state = ant.first
  for _ in range(3):
    key, key_action = jax.random.split(key)
    action = jnp.tile(jax.random.uniform(key_action, (8,), minval=-1.0, maxval=1.0),
                      (len(DIRECTIONS), 1))
    next_state = ant.step(state, action)
    assert np.all(np.asarray(next_state.done) == 0.0)
    v = _measured_velocity(state, next_state, ant.dt)
    ctrl_cost = ant.ctrl_cost_weight * np.sum(np.asarray(action) ** 2, axis=-1)
    term = _task_term(next_state.info["task"], v)
    np.testing.assert_allclose(next_state.metrics["task_velocity"], term, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(next_state.reward, term + ant.healthy_reward - ctrl_cost,
                               rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(next_state.metrics["speed"], np.linalg.norm(v, axis=-1),
                               rtol=1e-4, atol=1e-4)
    # Identical physics in the shared-seed envs: the direction only changes the task term.
    vx, vy = v[0]
    assert np.hypot(vx, vy) > 0.05  # the ant moves, so the signs below mean something
    np.testing.assert_allclose(v[SAME], np.tile(v[0], (6, 1)), atol=1e-5)
    np.testing.assert_allclose(
        next_state.metrics["task_velocity"][SAME],
        [np.hypot(vx, vy), vx, -vx, vy, -vy, (vx + vy) / math.sqrt(2)], rtol=1e-4, atol=1e-4)
    state = next_state


def test_hand_set_root_velocity_gives_the_task_terms(ant):
  # Torso at 0.9 m: the feet are off the floor for the whole step, so with zero action and zero
  # joint velocities the body translates at exactly the set planar velocity.
  v = np.array([1.2, -0.8])
  state = _with_root(ant.first, z=0.9, root_velocity_xy=v)
  next_state = ant.step(state, jnp.zeros((len(DIRECTIONS), 8)))
  assert np.all(np.asarray(next_state.done) == 0.0)  # still within healthy_z_range
  np.testing.assert_allclose(_measured_velocity(state, next_state, ant.dt),
                             np.tile(v, (len(DIRECTIONS), 1)), atol=1e-3)
  speed = np.hypot(*v)
  expected = [speed, 1.2, -1.2, -0.8, 0.8, 0.4 / math.sqrt(2), speed, speed]
  np.testing.assert_allclose(next_state.metrics["task_velocity"], expected, atol=2e-3)
  np.testing.assert_allclose(next_state.metrics["speed"], speed, atol=2e-3)
  np.testing.assert_allclose(next_state.reward, np.array(expected) + ant.healthy_reward, atol=2e-3)


def test_unhealthy_terminates_and_resets(ant):
  lifted = np.array([1, 0, 0, 1, 0, 0, 1, 0], bool)  # torso at 1.5 m: above healthy_z_range
  z = np.where(lifted, 1.5, np.asarray(ant.first.pipeline_state.q[:, 2]))
  state = _with_root(ant.first, z=jnp.asarray(z, jnp.float32))
  next_state = ant.step(state, jnp.zeros((len(DIRECTIONS), 8)))
  np.testing.assert_array_equal(next_state.info["terminated"], lifted.astype(np.float32))
  np.testing.assert_array_equal(next_state.info["truncation"], 0.0)
  np.testing.assert_array_equal(next_state.done, lifted.astype(np.float32))
  np.testing.assert_array_equal(next_state.info["steps"], np.where(lifted, 0, 1))
  final_obs, obs = np.asarray(next_state.info["final_obs"]), np.asarray(next_state.obs)
  assert np.all(final_obs[lifted, 0] > 1.0)  # s' is the unhealthy state (obs[0] is torso z)...
  np.testing.assert_array_equal(obs[lifted], np.asarray(ant.first.obs)[lifted])  # ...s the reset
  np.testing.assert_array_equal(np.asarray(next_state.pipeline_state.q)[lifted],
                                np.asarray(ant.first.pipeline_state.q)[lifted])
  np.testing.assert_array_equal(obs[~lifted], final_obs[~lifted])
  # The terminal step still pays its real reward (healthy reward included, as in Brax's Ant).
  assert np.all(np.abs(np.asarray(next_state.reward)[lifted] - ant.healthy_reward) < 0.5)


def test_time_limit_truncates_with_the_true_final_obs(ant):
  action = jnp.full((len(DIRECTIONS), 8), 0.2, jnp.float32)  # strong float32: a weak one retraces
  state = ant.first
  for t in range(1, EPISODE_LENGTH):
    state = ant.step(state, action)
    np.testing.assert_array_equal(state.done, 0.0)
    np.testing.assert_array_equal(state.info["steps"], t)
    np.testing.assert_array_equal(state.info["final_obs"], state.obs)
  before = state
  state = ant.step(before, action)
  np.testing.assert_array_equal(state.info["truncation"], 1.0)
  np.testing.assert_array_equal(state.info["terminated"], 0.0)
  np.testing.assert_array_equal(state.done, 1.0)
  np.testing.assert_array_equal(state.info["steps"], 0)
  np.testing.assert_array_equal(state.obs, ant.first.obs)
  # The same step without the time limit (steps counter rewound) reaches the true s'.
  rewound = before.replace(info={**before.info, "steps": jnp.zeros_like(before.info["steps"])})
  untruncated = ant.step(rewound, action)
  np.testing.assert_array_equal(untruncated.done, 0.0)
  np.testing.assert_allclose(state.info["final_obs"], untruncated.obs, rtol=1e-6, atol=1e-6)
  np.testing.assert_allclose(state.reward, untruncated.reward, rtol=1e-6)
  assert not np.allclose(state.info["final_obs"], state.obs)


def test_contact_forces_observation_and_cost(contact_ant):
  state = contact_ant.reset(jax.random.PRNGKey(0))
  assert state.obs.shape == (111,)
  np.testing.assert_array_equal(state.info["task"], [0.0, -1.0, 0.0])
  assert set(state.metrics) == METRIC_KEYS
  key = jax.random.PRNGKey(1)
  contact_costs = []
  for _ in range(12):  # the ant drops onto its feet within the first few steps
    key, key_action = jax.random.split(key)
    # Gentle actions: full-range random torques make this ant jump out of healthy_z_range.
    action = jax.random.uniform(key_action, (8,), minval=-0.3, maxval=0.3)
    next_state = contact_ant.step(state, action)
    assert float(next_state.done) == 0.0
    obs = np.asarray(next_state.obs)
    ps = next_state.pipeline_state
    np.testing.assert_array_equal(obs[:27], np.concatenate([ps.q[2:], ps.qd]))
    forces = obs[27:].reshape(14, 6)
    assert np.all(np.abs(forces) <= 1.0)  # clipped to contact_force_range
    np.testing.assert_array_equal(forces[[0, 1] + FUSED_BODIES], 0.0)  # only the feet collide
    contact_cost = 5e-4 * np.sum(forces.astype(np.float64) ** 2)
    v = _measured_velocity(state, next_state, contact_ant.dt)
    ctrl_cost = 0.5 * np.sum(np.asarray(action, np.float64) ** 2)
    expected = -v[0] + 1.0 - ctrl_cost - contact_cost  # direction -x
    assert float(next_state.reward) == pytest.approx(expected, abs=1e-5)
    contact_costs.append(contact_cost)
    state = next_state
  # The ant stands on its feet: contact forces and their cost are really there (and far above the
  # tolerance above, so a missing contact cost would fail).
  assert max(contact_costs) > 1e-3, contact_costs
  assert np.any(np.abs(forces[FEET]) > 0.0)


def test_one_compiled_step_serves_every_direction(ant):
  # New directions, new seeds, same shapes: no new trace, and each env's reward follows its task.
  directions = [10, 200, "-135", "+y", None, "30", "-x", 90]
  state = ant.reset(_keys(range(10, 18)), _tasks(directions))
  action = jnp.tile(jnp.linspace(-0.5, 0.5, 8), (len(directions), 1))
  for _ in range(2):
    next_state = ant.step(state, action)
    v = _measured_velocity(state, next_state, ant.dt)
    term = _task_term(_tasks(directions), v)
    np.testing.assert_allclose(next_state.metrics["task_velocity"], term, rtol=1e-4, atol=1e-4)
    state = next_state
  # One trace each for every test of this module (run in file order): the reset state and a
  # stepped state have one type, and the task is data.
  assert ant.traces == {"reset": 1, "step": 1}


def test_contact_forces_match_mujoco_on_the_unfused_ant(contact_ant):
  """MJX's post-constraint RNE on Brax's fused Ant, mapped to 14 bodies, equals MuJoCo's
  ``mj_rnePostConstraint`` on the unfused model (Ant-v3's bodies), with a converged solver."""
  model = mujoco.MjModel.from_xml_path(str(_ant_xml_path()))
  model.opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
  model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
  model.opt.iterations, model.opt.ls_iterations, model.opt.tolerance = 100, 50, 1e-12
  data = mujoco.MjData(model)
  state = contact_ant.reset(jax.random.PRNGKey(0))
  for _ in range(20):  # step until the ant stands on some of its feet
    state = contact_ant.step(state, jnp.full((8,), 0.1, jnp.float32))
    ps = state.pipeline_state
    data.qpos[:], data.qvel[:], data.ctrl[:] = ps.qpos, ps.qvel, ps.ctrl
    mujoco.mj_forward(model, data)
    if data.ncon >= 2:
      break
  mujoco.mj_rnePostConstraint(model, data)

  converged = {"opt.iterations": 100, "opt.ls_iterations": 50, "opt.tolerance": 1e-12}
  ant = AntTask(contact_forces=True, contact_force_range=(-1e6, 1e6))  # no clipping
  ant.sys = ant.sys.tree_replace(converged)
  forces = np.asarray(_jit(lambda p: ant._clipped_contact_forces(mjx.forward(ant.sys, p)))(ps))
  assert data.ncon > 0 and np.abs(data.cfrc_ext).max() > 1.0
  np.testing.assert_allclose(forces, data.cfrc_ext, atol=1e-3 * np.abs(data.cfrc_ext).max())
