"""The Brax Ant on MJX, with the source task and the directional target tasks as data.

Model and solver are those of ``brax.envs.ant.Ant`` for backend 'mjx' (brax's ``ant.xml``, Newton,
1 iteration, 4 line-search iterations, Euler damping off, 5 frames of 0.01 s: dt = 0.05 s).
Reward (the paper's speed rewards, see ``hyperjax.envs.tasks``):
``task_velocity(task, v_xy) + healthy_reward - ctrl_cost_weight * ||a||^2
[- contact_cost_weight * ||clip(cfrc_ext)||^2]``, with ``v_xy`` the torso's planar displacement
over one env step divided by dt (Brax's Ant forward velocity, in x and y).
Terminates (unhealthy) when the torso height leaves ``healthy_z_range``.
Observation: ``[qpos[2:], qvel]`` (27 dims); with ``contact_forces=True`` the Gym Ant-v3 layout,
27 + 14 bodies x 6 clipped external contact forces (111 dims).

The torso position is read from the free joint, ``q[:3]`` (which is the torso's ``xpos``), not from
``pipeline_state.x.pos[0]`` as Brax's Ant does: Brax's MJX pipeline fills ``x`` from the forward
pass *before* the last substep's integration, so ``x`` lags ``q`` by one substep, and on the first
step after a reset (whose ``x`` does not lag) it would measure only 4 of the 5 substeps' motion.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import PipelineEnv, State
from brax.io import mjcf
from etils import epath
from mujoco import mjx

from hyperjax.envs import tasks

_N_FRAMES = 5
_OBS_SIZE = 27


def _ant_xml_path() -> epath.Path:
  return epath.resource_path("brax") / "envs/assets/ant.xml"


def _unfused_body_index(path: epath.Path, nbody: int) -> np.ndarray:
  """Where each body of Brax's fused Ant sits in the unfused (Gym Ant-v3) body order.

  ``brax.io.mjcf.load`` fuses jointless bodies into their parents (the four static upper legs
  ``front_left_leg``...), which leaves 10 bodies instead of Ant-v3's 14. Fusing keeps the
  depth-first order of the bodies that remain, which are the world and the bodies with a joint.
  Only the feet collide in this model, so the fused bodies' external forces are exactly zero.
  """
  unfused = mujoco.MjModel.from_xml_path(str(path))
  index = np.array([0] + [b for b in range(1, unfused.nbody) if unfused.body_jntnum[b] > 0])
  if len(index) != nbody:
    raise ValueError(f"expected {nbody} bodies with joints in {path}, found {len(index)}")
  return index


class AntTask(PipelineEnv):
  """The MJX Ant whose reward is set by ``state.info['task']`` (one compiled step for all tasks)."""

  def __init__(
      self,
      task=None,
      ctrl_cost_weight: float = 0.5,
      contact_forces: bool = False,
      contact_cost_weight: float = 5e-4,
      healthy_reward: float = 1.0,
      terminate_when_unhealthy: bool = True,
      healthy_z_range: tuple[float, float] = (0.2, 1.0),
      contact_force_range: tuple[float, float] = (-1.0, 1.0),
      reset_noise_scale: float = 0.1,
  ):
    path = _ant_xml_path()
    sys = mjcf.load(path)
    # The MJX solver settings of brax.envs.ant.Ant(backend='mjx').
    sys = sys.tree_replace({
        "opt.solver": mujoco.mjtSolver.mjSOL_NEWTON,
        "opt.disableflags": mujoco.mjtDisableBit.mjDSBL_EULERDAMP,
        "opt.iterations": 1,
        "opt.ls_iterations": 4,
    })
    super().__init__(sys=sys, backend="mjx", n_frames=_N_FRAMES)
    self.default_task = jnp.asarray(tasks.SOURCE_TASK if task is None else task, jnp.float32)
    self._ctrl_cost_weight = ctrl_cost_weight
    self._contact_forces = bool(contact_forces)
    self._contact_cost_weight = contact_cost_weight
    self._healthy_reward = healthy_reward
    self._terminate_when_unhealthy = bool(terminate_when_unhealthy)
    self._healthy_z_range = tuple(float(z) for z in healthy_z_range)
    self._contact_force_range = tuple(float(f) for f in contact_force_range)
    self._reset_noise_scale = reset_noise_scale
    self._body_index = _unfused_body_index(path, sys.nbody)
    self._n_unfused_bodies = 14

  @property
  def observation_size(self) -> int:
    # Brax's PipelineEnv computes this with an un-jitted reset (seconds on MJX); it is static.
    return _OBS_SIZE + (6 * self._n_unfused_bodies if self._contact_forces else 0)

  def _clipped_contact_forces(self, pipeline_state) -> jax.Array:
    """Ant-v3's ``clip(cfrc_ext)``, (14, 6), from MJX's post-constraint RNE on this state.

    ``mjx.step`` does not fill ``cfrc_ext`` (as in MuJoCo, it is computed on demand); it is computed
    here from the contact forces of the last substep, as Gymnasium's Ant does after ``mj_step``.
    """
    data = mjx.rne_postconstraint(self.sys, pipeline_state)
    cfrc_ext = getattr(data, "_impl", data).cfrc_ext
    cfrc_ext = jnp.zeros((self._n_unfused_bodies, 6), cfrc_ext.dtype).at[self._body_index].set(
        cfrc_ext)
    low, high = self._contact_force_range
    return jnp.clip(cfrc_ext, low, high)

  def _obs_and_contact_cost(self, pipeline_state) -> tuple[jax.Array, jax.Array]:
    obs = jnp.concatenate([pipeline_state.q[2:], pipeline_state.qd])
    if not self._contact_forces:
      return obs, jnp.zeros((), jnp.float32)
    forces = self._clipped_contact_forces(pipeline_state)
    contact_cost = self._contact_cost_weight * jnp.sum(jnp.square(forces))
    return jnp.concatenate([obs, forces.reshape(-1)]), contact_cost

  def reset(self, rng: jax.Array, task: jax.Array | None = None) -> State:
    """Brax Ant's reset: uniform noise on qpos, normal noise on qvel; ``task`` None: the default."""
    _, key_q, key_qd = jax.random.split(rng, 3)
    low, high = -self._reset_noise_scale, self._reset_noise_scale
    q = self.sys.init_q + jax.random.uniform(key_q, (self.sys.q_size(),), minval=low, maxval=high)
    qd = high * jax.random.normal(key_qd, (self.sys.qd_size(),))
    pipeline_state = self.pipeline_init(q, qd)
    obs, _ = self._obs_and_contact_cost(pipeline_state)
    zero = jnp.zeros((), jnp.float32)
    task = self.default_task if task is None else jnp.asarray(task, jnp.float32)
    torso = pipeline_state.q[:3]
    metrics = dict(speed=zero, task_velocity=zero, x_position=torso[0], y_position=torso[1])
    return State(pipeline_state, obs, zero, zero, metrics, {"task": task})

  def step(self, state: State, action: jax.Array) -> State:
    """One env step (5 physics steps); the reward's task term is read from ``state.info['task']``."""
    pipeline_state0 = state.pipeline_state
    pipeline_state = self.pipeline_step(pipeline_state0, action)
    torso = pipeline_state.q[:3]  # the free joint's position is the torso's: see the module doc
    velocity_xy = (torso[:2] - pipeline_state0.q[:2]) / self.dt
    task_vel = tasks.task_velocity(state.info["task"], velocity_xy)

    min_z, max_z = self._healthy_z_range
    is_healthy = jnp.where((torso[2] < min_z) | (torso[2] > max_z), 0.0, 1.0)
    if self._terminate_when_unhealthy:
      healthy_reward = self._healthy_reward
      done = 1.0 - is_healthy
    else:
      healthy_reward = self._healthy_reward * is_healthy
      done = jnp.zeros_like(is_healthy)
    ctrl_cost = self._ctrl_cost_weight * jnp.sum(jnp.square(action))
    obs, contact_cost = self._obs_and_contact_cost(pipeline_state)
    reward = task_vel + healthy_reward - ctrl_cost - contact_cost
    metrics = dict(
        speed=jnp.linalg.norm(velocity_xy),
        task_velocity=task_vel,
        x_position=torso[0],
        y_position=torso[1],
    )
    # Strong float32 everywhere, so that the reset state and a stepped state have one type and the
    # jitted step is traced once.
    return state.replace(
        pipeline_state=pipeline_state,
        obs=obs,
        reward=jnp.asarray(reward, jnp.float32),
        done=jnp.asarray(done, jnp.float32),
        metrics=metrics,
    )
