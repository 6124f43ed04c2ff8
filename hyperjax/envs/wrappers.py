"""Episode limit and auto-reset that keep termination and truncation apart.

Brax's own ``EpisodeWrapper`` + ``AutoResetWrapper`` fold both into ``done`` and replace the
observation of the last step by the reset observation, so a trainer must either mask truncated
transitions or bootstrap from the wrong state. This wrapper returns, after every step:

- ``state.done``: 1 where the episode ended (terminated or truncated) and the env was reset;
- ``state.info['terminated']``: 1 where the env reached a terminal (unhealthy) state: no bootstrap;
- ``state.info['truncation']``: 1 where the time limit ended a live episode: bootstrap through it;
- ``state.info['final_obs']``: the true observation reached by this step (before any reset), the
  ``s'`` of the transition; ``state.obs`` is the observation the policy acts on next.

Reset goes back to the env's first state (as Brax does), which costs no extra physics step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State, Wrapper


class EpisodeAutoReset(Wrapper):
  """Time limit + auto-reset for a single (unbatched) env; vmap it for a batch."""

  def __init__(self, env, episode_length: int):
    super().__init__(env)
    if episode_length <= 0:
      raise ValueError(f"episode_length must be positive, got {episode_length}")
    self.episode_length = int(episode_length)

  def reset(self, rng: jax.Array, task: jax.Array | None = None) -> State:
    state = self.env.reset(rng, task)
    zero = jnp.zeros((), jnp.float32)
    info = dict(state.info)
    info.update(
        steps=jnp.zeros((), jnp.int32),
        terminated=zero,
        truncation=zero,
        final_obs=state.obs,
        first_pipeline_state=state.pipeline_state,
        first_obs=state.obs,
    )
    return state.replace(done=zero, info=info)

  def step(self, state: State, action: jax.Array) -> State:
    state = self.env.step(state, action)
    steps = state.info["steps"] + 1
    terminated = state.done.astype(jnp.float32)
    truncation = jnp.where(steps >= self.episode_length, 1.0 - terminated, 0.0)
    done = jnp.maximum(terminated, truncation)

    def where_done(first, current):
      return jnp.where(done > 0, first, current)

    pipeline_state = jax.tree.map(
        where_done, state.info["first_pipeline_state"], state.pipeline_state
    )
    obs = where_done(state.info["first_obs"], state.obs)
    info = dict(state.info)
    info.update(
        steps=jnp.where(done > 0, 0, steps).astype(jnp.int32),
        terminated=terminated,
        truncation=truncation,
        final_obs=state.obs,
    )
    return state.replace(pipeline_state=pipeline_state, obs=obs, done=done, info=info)
