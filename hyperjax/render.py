"""Watch a trained policy: one deterministic episode as a video and a top-down trajectory plot.

``hyperjax render --run RUN_DIR`` loads the policy of a pretrain run (the LLP: its actor and
observation statistics) or of a transfer run (one method's params for one direction and seed),
plays one episode without exploration noise from the initial state drawn with ``PRNGKey(seed)``,
and writes to ``--out`` (default: the run directory):

- ``episode-<label>.mp4`` (``.gif`` when no MP4 writer, imageio-ffmpeg, is installed): the Ant
  drawn by MuJoCo's offscreen renderer on the un-batched ``MjModel`` of Brax's ``ant.xml``, posed
  from the MJX states' ``qpos``, seen by a camera tracking the torso. The point mass has no MuJoCo
  model: its GIF is a dot drawn by matplotlib. A thin bar along the bottom edge shows progress.
- ``trajectory-<label>.png``: the top-down x-y path with the start marked and the target direction
  as an arrow (none for the source task, speed in any direction).

``<label>`` is ``<method>_<direction>_seed<seed>``, e.g. ``hlp_-x_seed0`` or ``pretrain_any_seed0``.
Videos have one frame per state, the reset state first: ``length + 1`` frames, at ``1 / dt`` fps;
``--frame-every K`` keeps every K-th state (and the last) at ``1 / (K dt)`` fps, so the video still
plays in real time, and ``--width`` sets the Ant's frame width (4:3): a small GIF for a README.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is first imported: unless set, this
module sets it to ``egl`` when JAX has a GPU (and EGL works) and to ``osmesa`` (software) otherwise.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import importlib.util
import os
import subprocess
import sys
import warnings
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hyperjax import runio

VIDEO_SIZE = (480, 640)   # (height, width) of an MP4; multiples of 16 for the H.264 encoder
GIF_SIZE = (240, 320)     # a GIF of 1000 frames stays a few tens of MB
POINT_GIF_INCHES, POINT_GIF_DPI = 4.0, 60
INSTALL_HINT = ("install OSMesa for software rendering (Debian/Ubuntu: apt-get install -y "
                "libosmesa6) or run where a GPU offers EGL")


class Episode(NamedTuple):
  """One deterministic episode, cut at termination.

  qpos: (length + 1, nq) positions of every state, the reset state first: the Ant's generalised
    positions (free joint first, so ``qpos[:, :2]`` is the torso's x-y), the point mass's x-y.
  rewards: (length,) the reward of each step.
  terminated: whether the episode ended in a terminal (unhealthy) state before ``steps``.
  dt: seconds of simulated time per step.
  """
  qpos: np.ndarray
  rewards: np.ndarray
  terminated: bool
  dt: float

  @property
  def xy(self) -> np.ndarray:
    return self.qpos[:, :2]

  @property
  def length(self) -> int:
    return int(self.rewards.shape[0])

  @property
  def ret(self) -> float:
    return float(np.sum(self.rewards, dtype=np.float64))


class RunPolicy(NamedTuple):
  """What ``load_run_policy`` finds in a run directory: everything ``rollout`` needs."""
  cfg: Any            # Config of the rendered method (pretrain: the run's)
  env: Any
  policy: Any         # ddpg.Policy
  params: Any         # trainable params of one (direction, seed)
  frozen: Any         # {'actor', 'obs_stats'} of the LLP, or {} for a pretrain run
  obs_stats: Any      # RunningStats the policy normalises with
  method: str         # 'pretrain' or a transfer method
  direction: str      # direction label: 'any' (source task), '+x', ..., or degrees
  seed: int
  note: str | None    # why the rendered policy may differ from the trained one, if it may


# Rollout -----------------------------------------------------------------------------------------

def _positions(pipeline_state) -> jax.Array:
  if isinstance(pipeline_state, jax.Array):   # the point mass: [p, v]
    return pipeline_state[:2]
  return pipeline_state.q                     # MJX: generalised positions


def make_rollout(env, policy, steps: int):
  """A jitted ``rollout_fn(params, frozen, obs_stats, task, key) -> (qpos, rewards, done)``.

  ``steps`` deterministic steps (the policy's action, no exploration noise) of the unwrapped env
  (no time limit, no auto-reset: a terminal state stays in the record) in one ``lax.scan``, from
  ``env.reset(key, task)``; ``qpos`` has ``steps + 1`` rows, the reset state's first.
  """
  if steps <= 0:
    raise ValueError(f"--steps must be positive, got {steps}")
  from hyperjax.envs import episode_env
  base = episode_env(env)   # the task observed as in training, if it was

  def rollout_fn(params, frozen, obs_stats, task, key):
    state = base.reset(key, task)

    def body(state, _):
      state = base.step(state, policy.apply(params, frozen, state.obs, obs_stats))
      return state, (_positions(state.pipeline_state), state.reward, state.done)

    _, (qpos, rewards, done) = jax.lax.scan(body, state, None, length=steps)
    return jnp.concatenate([_positions(state.pipeline_state)[None], qpos]), rewards, done

  return jax.jit(rollout_fn)


def rollout(cfg, env, policy, params, frozen, obs_stats, steps: int, direction, key) -> Episode:
  """One deterministic episode of at most ``steps`` steps, stopped at termination.

  Args:
    cfg: the policy's Config: ``obs_stats`` are used only with ``cfg.obs_norm`` (as in training).
    env: the env (``make_env``; wrappers are looked through).
    policy, params, frozen: ``policy.apply(params, frozen, obs, obs_stats)`` gives the action.
    direction: the task (None: the source task; '+x', ..., or degrees) of the reward.
    key: PRNG key of the initial state.
  """
  from hyperjax.envs import task_vector
  rollout_fn = make_rollout(env, policy, int(steps))
  stats = obs_stats if cfg.obs_norm else None
  qpos, rewards, done = jax.device_get(
      rollout_fn(params, frozen, stats, jnp.asarray(task_vector(direction)), key))
  length, terminated = episode_length(done, steps)
  return Episode(np.asarray(qpos[:length + 1]), np.asarray(rewards[:length]), terminated,
                 float(env.dt))


def episode_length(done, steps: int) -> tuple[int, bool]:
  """``(length, terminated)`` of a rollout's ``done`` flags (``make_rollout``): the steps up to
  and including the first terminal one, else all ``steps``."""
  ends = np.flatnonzero(np.asarray(done) > 0)
  return (int(ends[0]) + 1, True) if ends.size else (int(steps), False)


# Loading a run -----------------------------------------------------------------------------------

def _read_meta(run_dir: str) -> dict:
  if not os.path.isfile(os.path.join(run_dir, "config.json")):
    raise ValueError(f"{run_dir} is not a run directory (no config.json)")
  try:
    return runio.read_config(run_dir)
  except (OSError, ValueError) as e:
    raise ValueError(f"{run_dir}/config.json is unreadable ({e})") from None


def _pick(tree, index: int):
  return jax.tree.map(lambda x: np.asarray(x)[index], tree)


def _seed_index(seed_index: int, seeds: list) -> int:
  if not 0 <= seed_index < len(seeds):
    raise ValueError(f"--seed-index {seed_index} is out of range: the run has {len(seeds)} "
                     f"seed(s), indices 0..{len(seeds) - 1}")
  return seed_index


def load_run_policy(run_dir: str, method: str | None = None, direction=None,
                    seed_index: int = 0) -> RunPolicy:
  """The policy of one (direction, seed) of a pretrain or transfer run; one-line ValueErrors.

  Pretrain runs: the LLP (actor and observation statistics); ``direction`` (default: the run's
  own, the source task) only sets the reward. Transfer runs: ``method`` (default: the run's first)
  for ``direction`` (default: the run's first), which must be one the run trained.
  """
  from hyperjax import checkpoint
  from hyperjax.commands import build_env, run_groups
  from hyperjax.config import Config
  from hyperjax.ddpg import make_actor_policy
  from hyperjax.envs import direction_label
  meta = _read_meta(run_dir)
  kind = meta.get("kind")
  if kind == "pretrain":
    if method not in (None, "pretrain"):
      raise ValueError(f"{run_dir} is a pretrain run: --method applies to transfer runs only")
    cfg, frozen_all = checkpoint.load_llp(run_dir)
    seeds = meta.get("seeds") or [cfg.seed + i for i in range(len(jax.tree.leaves(frozen_all)[0]))]
    i = _seed_index(seed_index, seeds)
    label = direction_label(cfg.direction if direction is None else direction)
    cfg = dataclasses.replace(cfg, direction=None if label == "any" else label, task_set="any")
    env = build_env(cfg)
    policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                               cfg.layer_norm)
    frozen = _pick(frozen_all, i)
    return RunPolicy(cfg, env, policy, frozen["actor"], {}, frozen["obs_stats"], "pretrain",
                     label, int(seeds[i]), None)
  if kind != "transfer":
    raise ValueError(f"{run_dir} is neither a pretrain nor a transfer run (kind {kind!r})")

  from hyperjax.transfer import check_llp_fits, llp_index, make_policy
  try:
    methods, dirs, seeds = list(meta["methods"]), list(meta["directions"]), list(meta["seeds"])
    configs, llp_dir = dict(meta["configs"]), str(meta["llp"])
  except (KeyError, TypeError, ValueError) as e:
    raise ValueError(f"{run_dir}/config.json is not a transfer run's config ({e!r})") from None
  # What the run saved its params under: a method's label (hlp-film, hlp-anchor0.4, ...), one
  # per anchor weight of a weight list. --method takes a label, or a method that has one.
  groups = {m: run_groups(Config.from_dict(configs[m]), meta.get("anchors")) for m in methods}
  owner = {name: (m, w) for m in methods for name, w in groups[m]}
  method = groups[methods[0]][0][0] if method is None else method
  if method not in owner and method in groups:
    names = [name for name, _ in groups[method]]
    if len(names) > 1:
      raise ValueError(f"{run_dir} trained {method} at several anchor weights: pass --method "
                       f"{' or '.join(names)}")
    method = names[0]
  if method not in owner:
    raise ValueError(f"{run_dir} has no method {method!r}: it ran {', '.join(owner)}")
  trained, weight = owner[method]
  label = dirs[0] if direction is None else direction_label(direction)
  if label not in dirs:
    raise ValueError(f"{run_dir} did not train direction {label}: it has {', '.join(dirs)}")
  i = _seed_index(seed_index, seeds)
  cfg = dataclasses.replace(Config.from_dict(configs[trained]), actor_anchor=weight,
                            direction=label)
  llp_dir = runio.find_llp(run_dir, llp_dir)
  llp_cfg, frozen_all = checkpoint.load_llp(llp_dir)
  env = build_env(cfg)
  check_llp_fits(llp_cfg, frozen_all, env.observation_size, env.action_size)
  frozen = _pick(frozen_all, llp_index(seeds[i], len(jax.tree.leaves(frozen_all)[0])))
  policy = make_policy(cfg, llp_cfg, env.observation_size, env.action_size)
  batch_index = dirs.index(label) * len(seeds) + i   # commands.transfer's (direction, seed) order
  note = None
  if trained == "zeroshot":   # evaluated only: the LLP itself, nothing saved
    params, obs_stats = frozen["actor"], frozen["obs_stats"]
  else:
    params_dir = os.path.join(run_dir, method)
    if not os.path.isdir(params_dir):
      raise ValueError(f"{run_dir} has no params for {method} ({params_dir} is missing: did the "
                       f"run finish?)")
    stacked = checkpoint.load_tree(params_dir)
    if jax.tree.leaves(stacked)[0].shape[0] != len(dirs) * len(seeds):
      raise ValueError(f"{params_dir} does not hold the {len(dirs)} x {len(seeds)} (direction, "
                       f"seed) params that config.json describes")
    params = _pick(stacked, batch_index)
    obs_stats, note = _transfer_obs_stats(run_dir, method, batch_index, frozen, cfg)
  return RunPolicy(cfg, env, policy, params, frozen, obs_stats, method, label, int(seeds[i]), note)


def _transfer_obs_stats(run_dir, method, batch_index, frozen, cfg):
  """The observation statistics a transfer method acted with: ``<method>-obs_stats/`` when the run
  saved them, else the LLP's (where hlp and finetune started), with a note saying so."""
  from hyperjax import checkpoint
  from hyperjax.normalize import RunningStats
  path = os.path.join(run_dir, f"{method}-obs_stats")
  if os.path.isdir(path):
    tree = _pick(checkpoint.load_tree(path), batch_index)
    return RunningStats(tree["mean"], tree["var"], tree["count"]), None
  note = None
  if cfg.obs_norm:
    note = (f"{run_dir} holds no observation statistics of {method} ({path} is missing): "
            f"normalising with the LLP's, so the episode may differ from the trained policy's")
  return frozen["obs_stats"], note


# Drawing -----------------------------------------------------------------------------------------

def _with_progress_bar(frames: np.ndarray) -> np.ndarray:
  """A 3-pixel bar along the bottom edge, ``t / (n - 1)`` of the width: shows where the episode is
  and keeps consecutive frames distinct (GIF writers merge identical ones)."""
  frames = np.array(frames, np.uint8, copy=True)
  n, _, width = frames.shape[:3]
  for t in range(n):
    filled = int(round(width * t / max(n - 1, 1)))
    frames[t, -3:, :filled] = (255, 210, 0)
    frames[t, -3:, filled:] = (40, 40, 40)
  return frames


def direction_text(direction: str) -> str:
  """'any' as the source task, an angle with its degree sign, '+x' etc. as they are."""
  if direction == "any":
    return "any (source task)"
  return direction if direction[-1].isalpha() else f"{direction}\N{DEGREE SIGN}"


def _task_arrow(direction: str):
  """The unit vector of a target direction, None for the source task."""
  from hyperjax.envs import task_vector
  task = task_vector(None if direction == "any" else direction)
  return None if task[0] > 0 else np.asarray(task[1:], np.float64)


def _bounds(xy: np.ndarray, arrow) -> tuple[np.ndarray, np.ndarray, float]:
  """Axis limits (low, high) around the path and the arrow, and the arrow's length."""
  low, high = xy.min(0), xy.max(0)
  extent = float(max(np.max(high - low), 1e-3))
  arrow_length = 0.3 * max(extent, 1.0)
  if arrow is not None:
    tip = xy[0] + arrow_length * arrow
    low, high = np.minimum(low, tip), np.maximum(high, tip)
  center, half = (low + high) / 2, 0.54 * max(float(np.max(high - low)), 1.0)   # square, 8% margin
  return center - half, center + half, arrow_length


def _draw_path(ax, xy, direction, arrow_length, path_label):
  ax.plot(xy[:, 0], xy[:, 1], color="tab:blue", lw=1.5, label=path_label)
  ax.plot(*xy[0], "o", color="tab:green", ms=7, label="start")
  ax.plot(*xy[-1], "s", color="tab:red", ms=6, label="end")
  arrow = _task_arrow(direction)
  if arrow is not None:
    tip = xy[0] + arrow_length * arrow
    ax.annotate("", xy=tip, xytext=xy[0],
                arrowprops=dict(arrowstyle="-|>", color="black", lw=1.8, mutation_scale=16))
    ax.plot([], [], color="black", lw=1.8, label=f"target direction {direction_text(direction)}")


def write_trajectory_png(episode: Episode, path: str, title: str, direction: str = "any",
                         path_label: str = "torso path") -> str:
  """Top-down x-y path (metres) of the torso (point: the mass), the start marked, the target
  direction drawn from the start as an arrow (none for ``direction`` 'any')."""
  from matplotlib.backends.backend_agg import FigureCanvasAgg
  from matplotlib.figure import Figure
  xy = episode.xy
  low, high, arrow_length = _bounds(xy, _task_arrow(direction))
  fig = Figure(figsize=(5.0, 5.0), dpi=120)
  FigureCanvasAgg(fig)
  ax = fig.add_subplot()
  _draw_path(ax, xy, direction, arrow_length, path_label)
  ax.set_xlim(low[0], high[0])
  ax.set_ylim(low[1], high[1])
  ax.set_aspect("equal", adjustable="box")
  ax.set_xlabel("x (m)")
  ax.set_ylabel("y (m)")
  ax.set_title(title, fontsize=9)
  ax.grid(alpha=0.3)
  ax.legend(loc="best", fontsize=8)
  fig.tight_layout()
  fig.savefig(path)
  return path


def point_frames(episode: Episode, direction: str = "any") -> np.ndarray:
  """(length + 1, H, W, 3) uint8: the point mass as a dot moving along its (faint) path."""
  from matplotlib.backends.backend_agg import FigureCanvasAgg
  from matplotlib.figure import Figure
  xy = episode.xy
  low, high, arrow_length = _bounds(xy, _task_arrow(direction))
  fig = Figure(figsize=(POINT_GIF_INCHES, POINT_GIF_INCHES), dpi=POINT_GIF_DPI)
  canvas = FigureCanvasAgg(fig)
  ax = fig.add_subplot()
  ax.plot(xy[:, 0], xy[:, 1], color="tab:blue", lw=1.0, alpha=0.3)
  arrow = _task_arrow(direction)
  if arrow is not None:
    ax.annotate("", xy=xy[0] + arrow_length * arrow, xytext=xy[0],
                arrowprops=dict(arrowstyle="-|>", color="black", lw=1.5))
  ax.set_xlim(low[0], high[0])
  ax.set_ylim(low[1], high[1])
  ax.set_aspect("equal", adjustable="box")
  ax.set_xlabel("x (m)")
  ax.set_ylabel("y (m)")
  dot, = ax.plot(*xy[0], "o", color="tab:red", ms=9)
  fig.tight_layout()
  frames = []
  for t in range(len(xy)):
    dot.set_data([xy[t, 0]], [xy[t, 1]])
    ax.set_title(f"t = {t * episode.dt:.1f} s", fontsize=9)
    canvas.draw()
    frames.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
  return np.stack(frames)


# MuJoCo offscreen rendering ----------------------------------------------------------------------

@contextlib.contextmanager
def _quiet_fork():
  """JAX warns on every ``os.fork``; a child that execs at once (a probe, ffmpeg) is safe."""
  with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message="os.fork", category=RuntimeWarning)
    yield


def _egl_works() -> bool:
  """Whether an EGL context can be made, tried in a child process: once a process has imported
  PyOpenGL for one platform it cannot switch to another."""
  code = "import mujoco; c = mujoco.GLContext(16, 16); c.make_current(); c.free()"
  try:
    with _quiet_fork():
      proc = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, MUJOCO_GL="egl"),
                            capture_output=True, timeout=120)
  except (OSError, subprocess.SubprocessError):
    return False
  return proc.returncode == 0


def gl_backend() -> str:
  """``MUJOCO_GL`` if set, else 'egl' with a GPU whose EGL works, else 'osmesa'."""
  chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
  if chosen:
    return chosen
  return "egl" if jax.default_backend() == "gpu" and _egl_works() else "osmesa"


def _import_mujoco():
  """MuJoCo, with ``MUJOCO_GL`` (and PyOpenGL's platform) set before its first import."""
  backend = gl_backend()
  os.environ.setdefault("MUJOCO_GL", backend)
  if backend in ("osmesa", "egl"):
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
  import mujoco
  return mujoco


def _gl_context_class(backend: str):
  if backend == "osmesa":
    from mujoco.osmesa import GLContext
    return GLContext
  if backend == "egl":
    from mujoco.egl import GLContext
    return GLContext
  return None   # another MUJOCO_GL: the class MuJoCo chose for it


def make_renderer(height: int, width: int, model=None):
  """A ``mujoco.Renderer`` of ``model`` (None: ``ant_model``) of ``height x width`` pixels; a
  one-line ValueError saying what to install when no offscreen OpenGL context can be made."""
  backend = gl_backend()
  mujoco = _import_mujoco()
  model = ant_model(height, width) if model is None else model
  gl_module = importlib.import_module(mujoco.Renderer.__module__).gl_context
  previous = getattr(gl_module, "GLContext", None)
  try:
    # MuJoCo fixes its context class when first imported, and the MJX env may have imported it
    # before MUJOCO_GL was set: the class is chosen here, for this renderer only.
    gl_module.GLContext = _gl_context_class(backend) or previous
    return mujoco.Renderer(model, height, width)
  except Exception as e:  # PyOpenGL and the GL libraries fail in many ways; the user needs one line
    reason = " ".join(f"{type(e).__name__}: {e}".split())[:300]
    raise ValueError(f"cannot render the Ant offscreen with MUJOCO_GL={backend} ({reason}); "
                     f"{INSTALL_HINT}") from None
  finally:
    gl_module.GLContext = previous


def ant_model(height: int, width: int, floor_half_size: float = 40.0):
  """The un-batched ``MjModel`` of Brax's ``ant.xml`` (the MJX Ant's model, its bodies unfused),
  with an offscreen buffer of at least ``height x width`` and a floor of ``floor_half_size`` m
  whose checker squares keep their size."""
  from hyperjax.envs.ant import _ant_xml_path
  mujoco = _import_mujoco()
  model = mujoco.MjModel.from_xml_path(str(_ant_xml_path()))
  model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
  model.vis.global_.offheight = max(model.vis.global_.offheight, height)
  floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
  if floor >= 0 and floor_half_size > model.geom_size[floor, 0]:
    material = model.geom_matid[floor]
    if material >= 0:
      model.mat_texrepeat[material] *= floor_half_size / model.geom_size[floor, 0]
    model.geom_size[floor, :2] = floor_half_size
  return model


def render_frames(qpos_list, height: int = VIDEO_SIZE[0], width: int = VIDEO_SIZE[1], *,
                  distance: float = 5.0, elevation: float = -20.0,
                  azimuth: float = 90.0) -> np.ndarray:
  """The Ant in each pose of ``qpos_list`` (n, nq), seen by a camera tracking the torso.

  Returns:
    (n, height, width, 3) uint8 frames, a progress bar along the bottom edge.

  Raises:
    ValueError: one line, when the poses are not the Ant's or nothing can render offscreen.
  """
  qpos = np.asarray(qpos_list, np.float64)
  if qpos.ndim != 2 or qpos.shape[0] == 0:
    raise ValueError(f"expected a non-empty (n, nq) array of Ant poses, got shape {qpos.shape}")
  reach = float(np.max(np.abs(qpos[:, :2]))) + 2.0 * distance + 10.0
  model = ant_model(height, width, floor_half_size=max(40.0, reach))
  if qpos.shape[1] != model.nq:
    raise ValueError(f"expected Ant poses with {model.nq} coordinates, got {qpos.shape[1]}")
  renderer = make_renderer(height, width, model)
  mujoco = _import_mujoco()
  data = mujoco.MjData(model)
  camera = mujoco.MjvCamera()
  camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
  camera.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
  camera.distance, camera.elevation, camera.azimuth = distance, elevation, azimuth
  light_xy = model.light_pos[:, :2].copy()
  frames = np.empty((len(qpos), height, width, 3), np.uint8)
  try:
    for t, q in enumerate(qpos):
      data.qpos[:] = q
      model.light_pos[:, :2] = light_xy + q[:2]   # the shadow map follows the Ant
      mujoco.mj_forward(model, data)
      renderer.update_scene(data, camera=camera)
      frames[t] = renderer.render()
  finally:
    renderer.close()
  return _with_progress_bar(frames)


# Writing -----------------------------------------------------------------------------------------

def has_mp4_writer() -> bool:
  """Whether imageio can write MP4 (imageio-ffmpeg with its ffmpeg binary)."""
  if importlib.util.find_spec("imageio_ffmpeg") is None:
    return False
  try:
    import imageio_ffmpeg
    return bool(imageio_ffmpeg.get_ffmpeg_exe())
  except (RuntimeError, OSError):
    return False


def write_video(frames: np.ndarray, stem: str, fps: float, mp4: bool | None = None) -> str:
  """Writes ``stem + '.mp4'`` (``mp4`` None: when ``has_mp4_writer()``) or ``stem + '.gif'``."""
  mp4 = has_mp4_writer() if mp4 is None else mp4
  if mp4:
    import imageio.v2 as iio
    path = stem + ".mp4"
    with _quiet_fork():
      iio.mimwrite(path, list(frames), fps=fps, codec="libx264", quality=7, macro_block_size=16,
                   pixelformat="yuv420p")
    return path
  import imageio.v3 as iio
  path = stem + ".gif"
  iio.imwrite(path, np.asarray(frames), extension=".gif", duration=1000.0 / fps, loop=0)
  return path


def frame_indices(num_states: int, every: int) -> np.ndarray:
  """Every ``every``-th state from the reset state on, and the last state always (so that a
  video ends where the episode ended)."""
  keep = np.arange(0, num_states, every)
  return keep if keep[-1] == num_states - 1 else np.append(keep, num_states - 1)


def video_size(width: int | None, mp4: bool) -> tuple[int, int]:
  """(height, width) of the Ant's frames: the default size of the format, or ``width`` at 4:3
  (rounded to multiples of 16 for the H.264 encoder of an MP4)."""
  if width is None:
    return VIDEO_SIZE if mp4 else GIF_SIZE
  height = width * 3 // 4
  if mp4:
    width, height = width // 16 * 16, height // 16 * 16   # width >= 64 (render_command)
  return height, width


def render_command(args) -> list[str]:
  """``hyperjax render``: the episode video and trajectory PNG of one policy of a run (module
  docstring); returns the written paths, printed one a line."""
  if args.steps is not None and args.steps <= 0:
    raise ValueError(f"--steps must be positive, got {args.steps}")
  every = getattr(args, "frame_every", 1)
  if every <= 0:
    raise ValueError(f"--frame-every must be positive, got {every}")
  width = getattr(args, "width", None)
  if width is not None and not 64 <= width <= 4096:
    raise ValueError(f"--width must be between 64 and 4096 pixels, got {width}")
  run = args.run
  if not run.strip():   # `make render` without RUN=
    raise ValueError("--run is empty: name a pretrain or transfer run directory "
                     "(make render RUN=runs/<run>)")
  if runio.is_archive(run):   # a packed pretrain run (docs/*/pre.tgz): unpacked for the process
    if not args.out:
      raise ValueError(f"--run {run} is an archive: pass --out, the folder for the video")
    run = runio.unpack_llp_archive(run, option="--run")
  spec = load_run_policy(run, args.method, args.dir, args.seed_index)
  out = args.out or run
  runio.make_dirs(out, "output folder")   # before the rollout and the frames, not after
  steps = spec.cfg.episode_length if args.steps is None else args.steps
  mp4 = has_mp4_writer()
  if spec.cfg.env == "ant":
    make_renderer(16, 16).close()   # fail before the MJX compile if nothing can render
  if spec.note:
    print(f"[render] note: {spec.note}", file=sys.stderr)
  direction = None if spec.direction == "any" else spec.direction
  episode = rollout(spec.cfg, spec.env, spec.policy, spec.params, spec.frozen, spec.obs_stats,
                    steps, direction, jax.random.PRNGKey(spec.seed))
  keep = frame_indices(episode.length + 1, every)
  print(f"[render] {spec.method}, direction {spec.direction}, seed {spec.seed}: return "
        f"{episode.ret:.1f} over {episode.length} steps; drawing {len(keep)} frames",
        file=sys.stderr)
  if spec.cfg.env == "ant":
    height, width = video_size(width, mp4)
    frames = render_frames(episode.qpos[keep], height, width)
  else:
    frames = _with_progress_bar(point_frames(episode, spec.direction)[keep])
    mp4 = False   # a few hundred small frames: a GIF plays everywhere
  label = f"{spec.method}_{spec.direction}_seed{spec.seed}"
  ended = ", terminated" if episode.terminated else ""
  title = (f"{spec.method} ({spec.cfg.env}), direction {direction_text(spec.direction)}, "
           f"seed {spec.seed}\nreturn {episode.ret:.1f} over {episode.length} steps{ended}")
  path_label = "torso path" if spec.cfg.env == "ant" else "point path"
  paths = [write_video(frames, os.path.join(out, f"episode-{label}"), 1.0 / (every * episode.dt),
                       mp4),
           write_trajectory_png(episode, os.path.join(out, f"trajectory-{label}.png"), title,
                                spec.direction, path_label)]
  for path in paths:
    print(path)
  return paths
