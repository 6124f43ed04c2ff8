"""Configuration: one frozen dataclass (static shapes and loop lengths) plus the traced
hyperparameters it yields (values that may be vmapped over), and the presets.

Every field's ``doc`` metadata is the single source of the CLI's ``--help`` text.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Optional, Tuple

import jax.numpy as jnp
from flax import struct

from hyperjax.envs import ENV_NAMES, check_task_set, parse_direction, task_vector
from hyperjax.modulation import MODULATIONS

METHODS = ("hlp", "finetune", "scratch", "zeroshot", "mixture")
PAPER_METHODS = ("hlp", "finetune", "scratch", "zeroshot")   # what --method all runs
ANCHORED_METHODS = ("hlp", "finetune")   # what actor_anchor applies to: one frozen LLP's action
ENV_OVERLAPS = ("off", "delay", "stream")
WARMUP_ACTIONS = ("uniform", "policy")
EVAL_PRECISIONS = ("default", "highest")
EVAL_STEPS = ("shared", "apart")
# An eval episode may span at most this many chunks (the staggered groups of eval envs).
MAX_EVAL_GROUPS = 8
MAX_FINAL_EVAL_ENVS = 1 << 16   # as many episodes as `hyperjax evaluate --episodes` takes


def _field(default, doc: str, traced: bool = False):
  return dataclasses.field(default=default, metadata={"doc": doc, "traced": traced})


@dataclasses.dataclass(frozen=True)
class Config:
  """Everything needed to rebuild the networks and repeat a run."""
  # Task.
  env: str = _field("ant", "environment: ant (MJX) or point (pure-JAX point mass)")
  direction: Optional[str] = _field(None, "task direction: none for the source task (speed in any "
                                    "direction), else +x, -x, +y, -y or degrees")
  episode_length: int = _field(1000, "time limit of an episode in env steps")
  contact_forces: bool = _field(False, "ant only: 111-dim Ant-v3 observation and contact cost")
  task_set: str = _field("any", "pretraining tasks (direction none): any (the source task), "
                         "directions (a direction drawn uniformly in [0, 360) degrees per env and "
                         "episode) or axes (one of +x, -x, +y, -y per env and episode)")
  observe_task: bool = _field(False, "append the task's direction [u_x, u_y] to the observation "
                              "([0, 0] for the speed task); transfer inherits it from the LLP")
  # Budget and scale.
  steps: int = _field(1_000_000, "total env steps of the training envs, warm-up included; "
                    "rounded up to whole evaluation chunks")
  num_envs: int = _field(1024, "parallel training envs")
  num_eval_envs: int = _field(16, "parallel evaluation envs: episodes per eval point")
  final_eval_envs: int = _field(0, "episodes of the final evaluation and of each target check, "
                                "from the initial states `hyperjax evaluate --episodes N` draws "
                                "(PRNGKey(0), the same for every seed); a target return is "
                                "then judged by these episodes alone (a row reaching it is "
                                "checked); 0: the rows' num_eval_envs eval envs and their own "
                                "first states")
  eval_every: int = _field(1_024_000, "env steps between evaluations (a chunk); a chunk shorter "
                           "than an episode staggers the eval episodes: each spans several "
                           f"chunks (at most {MAX_EVAL_GROUPS}), one ending per chunk")
  warmup_steps: int = _field(65_536, "env steps of warm-up actions before learning")
  warmup_actions: str = _field("uniform", "the warm-up's actions: uniform (random in [-1, "
                               "1]) or policy (the initial policy's, with the exploration "
                               "noise: for transfer, the pretrained LLP's own gait)")
  critic_warmup_steps: int = _field(0, "env steps after the warm-up in which only the critics "
                                    "learn: the actor (LLP or HLP) is held as it started, so it "
                                    "follows no gradient of an untrained critic")
  buffer_size: int = _field(4_194_304, "replay capacity in transitions (per seed)")
  batch_size: int = _field(8192, "transitions per gradient update")
  updates_per_step: int = _field(8, "gradient updates per iteration (one step of all envs)")
  policy_delay: int = _field(2, "critic updates per actor and target update (TD3's delay)")
  n_step: int = _field(3, "length of the n-step return in the critic target (1: the paper's eq. 1)")
  obs_norm: bool = _field(True, "normalise observations with running mean and variance")
  layer_norm: bool = _field(True, "layer norm in every hidden layer of critics, actor and HLP")
  actor_hidden: Tuple[int, ...] = _field((256, 256), "hidden layer widths of the actor (LLP)")
  critic_hidden: Tuple[int, ...] = _field((512, 512), "hidden layer widths of each critic")
  critic_atoms: int = _field(0, "distributional critics (C51, as in FastTD3): atoms of each "
                             "critic's return distribution, evenly spaced over [critic_v_min, "
                             "critic_v_max]; 0: one value per critic (the paper's)")
  critic_v_min: float = _field(-500.0, "lowest return of the distributional critics' support; "
                               "returns beyond it are clipped to it, so it must cover the task's "
                               "(scaled) returns, negative ones included")
  critic_v_max: float = _field(500.0, "highest return of the distributional critics' support")
  max_grad_norm: float = _field(0.0, "clip gradients to this global norm (0: off)")
  critic_dtype: str = _field("float32", "matmul precision of the critics: float32, or bfloat16 "
                             "(mixed precision: bf16 products, f32 accumulation and params)")
  update_unroll: int = _field(1, "unroll factor of the scan over one iteration's gradient "
                              "updates (fewer device loop steps, longer compile)")
  flat_optimizer: bool = _field(False, "Adam and the targets' Polyak averaging on each network's "
                                "parameters as one flat vector (a few kernels per network "
                                "instead of one per parameter array; the same arithmetic)")
  presample: bool = _field(True, "draw all of an iteration's batches before its updates, in one "
                           "vmapped gather (false: each update draws its own; the same batches)")
  env_overlap: str = _field("off", "experimental: off; delay (an iteration's gradient updates "
                            "sample the buffer as it was before that iteration's env step, so "
                            "the two are independent); stream (delay, with the env step put on a "
                            "second GPU stream, to run beside the updates; aborts inside XLA "
                            "on jax 0.11.2's GPU backend)")
  eval_precision: str = _field("default", "matmul precision of the deterministic evaluation "
                               "(the chunk rows' eval envs, target checks, the final "
                               "evaluation): default (on an H100, float32 dots in TF32) or "
                               "highest (float32: the policy's forward pass and MJX's step); "
                               "highest steps the eval envs apart (eval_step), the training "
                               "envs and updates keep the default")
  eval_step: str = _field("shared", "how a chunk steps its eval envs: shared (in the training "
                          "envs' batched env step) or apart (a step of their own, as a target "
                          "check's; forced by eval_precision highest)")
  # Traced hyperparameters (may be vmapped over).
  actor_lr: float = _field(3e-4, "Adam learning rate of the actor (LLP or HLP)", True)
  critic_lr: float = _field(3e-4, "Adam learning rate of the critics", True)
  gamma: float = _field(0.99, "discount factor, in (0, 1)", True)
  tau: float = _field(0.005, "Polyak rate of the target networks, in (0, 1]", True)
  expl_noise: float = _field(0.1, "std of Gaussian exploration noise on the env action (largest)",
                             True)
  expl_noise_min: float = _field(-1.0, "smallest per-env exploration std (spread linearly over the "
                                 "envs up to expl_noise); negative: same as expl_noise", True)
  target_noise: float = _field(0.2, "std of target policy smoothing noise", True)
  target_noise_clip: float = _field(0.5, "clip of target policy smoothing noise", True)
  reward_scale: float = _field(1.0, "multiplies rewards in the critic target", True)
  # Transfer.
  method: str = _field("hlp", "transfer method: hlp, finetune, scratch or zeroshot")
  actor_anchor: float = _field(0.0, "transfer (hlp, finetune): weight of a behaviour-cloning "
                               "term that keeps the env action near the frozen LLP's own, as "
                               "in TD3+BC: the actor loss is -Q / mean|Q| + actor_anchor * "
                               "mean((a - a_LLP)^2); 0: off (the paper's eq. 2 and 4). A comma "
                               "list (transfer's --actor-anchor 0,0.4,1) trains every weight in "
                               "one program", True)
  actor_anchor_decay_steps: int = _field(0, "env steps after the warm-up over which actor_anchor "
                                         "falls linearly to 0, as in TD3-BC's online "
                                         "fine-tuning (Beeson & Montana, 2022); 0: constant")
  modulation: str = _field("hadamard", "how the HLP changes an LLP layer: "
                           + ", ".join(MODULATIONS))
  modulate_layers: Tuple[int, ...] = _field((), "LLP hidden layers the HLP modulates (empty: all)")
  lora_rank: int = _field(4, "rank of the lora modulation")
  hyper_hidden: Tuple[int, ...] = _field((256, 256), "hidden layer widths of the HLP trunk")
  levels: int = _field(2, "hyperarchy depth: 2 is the paper's HLP over the LLP; 3+ add "
                       "hypernetworks that each modulate the trunk of the level below")
  seed: int = _field(0, "first seed; seeds are seed, seed+1, ...")

  # Derived sizes -------------------------------------------------------------------------------
  @property
  def iters_per_chunk(self) -> int:
    return max(self.eval_every // self.num_envs, 1)

  @property
  def eval_groups(self) -> int:
    """Groups of ``num_eval_envs`` eval envs whose episodes are staggered by a chunk: an episode
    spans this many chunks (1 when a chunk holds a whole episode), and one group's ends with
    each chunk, so each chunk still gives an eval row (from the ``eval_groups``-th on)."""
    return -(-self.episode_length // self.iters_per_chunk)

  @property
  def warmup_iters(self) -> int:
    return max(math.ceil(self.warmup_steps / self.num_envs), self.n_step)

  def _updates_in(self, env_steps: int) -> int:
    """Gradient updates, counted from the first chunk's, of ``env_steps`` after the warm-up."""
    return -(-env_steps // self.num_envs) * self.updates_per_step

  @property
  def critic_warmup_updates(self) -> int:
    """Gradient updates before the actor's first step."""
    return self._updates_in(self.critic_warmup_steps)

  @property
  def anchor_decay_updates(self) -> int:
    """Gradient updates over which ``actor_anchor`` falls to 0."""
    return self._updates_in(self.actor_anchor_decay_steps)

  @property
  def num_chunks(self) -> int:
    remaining = self.steps - self.warmup_iters * self.num_envs
    return max(-(-remaining // (self.iters_per_chunk * self.num_envs)), 0)   # ceil: >= steps

  @property
  def total_steps(self) -> int:
    """Env steps actually run by the training envs: warm-up + whole chunks, ``steps`` rounded up
    to the next chunk boundary (a 1M-step budget runs at least 1M steps)."""
    return (self.warmup_iters + self.num_chunks * self.iters_per_chunk) * self.num_envs

  def hparams(self) -> "HParams":
    return HParams(
        actor_lr=jnp.float32(self.actor_lr), critic_lr=jnp.float32(self.critic_lr),
        gamma=jnp.float32(self.gamma), tau=jnp.float32(self.tau),
        expl_noise=jnp.float32(self.expl_noise),
        expl_noise_min=jnp.float32(self.expl_noise if self.expl_noise_min < 0
                                   else self.expl_noise_min),
        target_noise=jnp.float32(self.target_noise),
        target_noise_clip=jnp.float32(self.target_noise_clip),
        reward_scale=jnp.float32(self.reward_scale),
        actor_anchor=jnp.float32(self.actor_anchor),
        task=jnp.asarray(task_vector(self.direction)))

  def to_dict(self) -> dict:
    return dataclasses.asdict(self)

  @classmethod
  def from_dict(cls, d: dict) -> "Config":
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - set(fields))
    if unknown:
      raise ValueError(f"unknown config field(s): {', '.join(unknown)}")
    kwargs = {}
    for k, v in d.items():
      if isinstance(fields[k].default, tuple) and isinstance(v, list):
        v = tuple(v)
      kwargs[k] = v
    return cls(**kwargs).validate()

  def validate(self) -> "Config":
    """Raises ValueError (one line) for a config that cannot run."""
    if self.env not in ENV_NAMES:
      raise ValueError(f"unknown env {self.env!r}: expected one of {', '.join(ENV_NAMES)}")
    parse_direction(self.direction)
    check_task_set(self.task_set, self.direction)
    for name in ("episode_length", "steps", "num_envs", "num_eval_envs", "eval_every",
                 "buffer_size", "batch_size", "updates_per_step", "policy_delay", "n_step",
                 "lora_rank"):
      if getattr(self, name) <= 0:
        raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
    for name in ("warmup_steps", "critic_warmup_steps", "actor_anchor_decay_steps"):
      if getattr(self, name) < 0:
        raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
    if not 0 <= self.final_eval_envs <= MAX_FINAL_EVAL_ENVS:
      raise ValueError(f"final_eval_envs must be between 0 and {MAX_FINAL_EVAL_ENVS}, got "
                       f"{self.final_eval_envs}")
    if self.warmup_actions not in WARMUP_ACTIONS:
      raise ValueError(f"unknown warmup_actions {self.warmup_actions!r}: expected one of "
                       f"{', '.join(WARMUP_ACTIONS)}")
    if not 0.0 < self.gamma < 1.0:
      raise ValueError(f"gamma must be in (0, 1), got {self.gamma}")
    if not 0.0 < self.tau <= 1.0:
      raise ValueError(f"tau must be in (0, 1], got {self.tau}")
    for name in ("actor_lr", "critic_lr"):
      if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
        raise ValueError(f"{name} must be a positive finite number, got {getattr(self, name)}")
    for name in ("expl_noise", "target_noise", "target_noise_clip", "reward_scale",
                 "max_grad_norm", "actor_anchor"):
      value = getattr(self, name)
      if not (value >= 0 and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number >= 0, got {value}")
    if not math.isfinite(self.expl_noise_min):
      raise ValueError(f"expl_noise_min must be finite, got {self.expl_noise_min}")
    if self.eval_groups > MAX_EVAL_GROUPS:
      need = -(-self.episode_length // MAX_EVAL_GROUPS) * self.num_envs
      raise ValueError(f"eval_every={self.eval_every} gives chunks of {self.iters_per_chunk} "
                       f"iterations: an eval episode ({self.episode_length} steps) would span "
                       f"{self.eval_groups} chunks, more than {MAX_EVAL_GROUPS}; set "
                       f"eval_every >= {need}")
    rows = self.buffer_size // self.num_envs
    if rows < self.n_step + 1:
      raise ValueError(f"buffer_size={self.buffer_size} is too small for {self.num_envs} envs "
                       f"and n_step={self.n_step}")
    if self.batch_size > rows * self.num_envs:
      raise ValueError(f"batch_size={self.batch_size} is larger than the buffer "
                       f"({rows * self.num_envs} transitions)")
    if self.num_chunks < 1:
      raise ValueError(f"steps={self.steps} is too few for one evaluation chunk after warm-up: "
                       f"need more than the warm-up's {self.warmup_iters * self.num_envs}")
    if self.critic_warmup_steps >= self.total_steps - self.warmup_iters * self.num_envs:
      after = self.total_steps - self.warmup_iters * self.num_envs
      raise ValueError(f"critic_warmup_steps={self.critic_warmup_steps} leaves the actor no "
                       f"step to learn in: the run has {after} env steps after its warm-up")
    # zeroshot trains nothing, so a weight there is ignored (transfer wrote one for it before
    # 2026-12-23: those runs still load, for render and --resume).
    if self.actor_anchor > 0 and self.method not in ANCHORED_METHODS + ("zeroshot",):
      raise ValueError(f"actor_anchor keeps the action near one frozen LLP's: it applies to "
                       f"the methods hlp and finetune, not {self.method}")
    if self.env_overlap not in ENV_OVERLAPS:
      raise ValueError(f"unknown env_overlap {self.env_overlap!r}: expected one of "
                       f"{', '.join(ENV_OVERLAPS)}")
    if self.eval_precision not in EVAL_PRECISIONS:
      raise ValueError(f"unknown eval_precision {self.eval_precision!r}: expected one of "
                       f"{', '.join(EVAL_PRECISIONS)}")
    if self.eval_step not in EVAL_STEPS:
      raise ValueError(f"unknown eval_step {self.eval_step!r}: expected one of "
                       f"{', '.join(EVAL_STEPS)}")
    if self.critic_dtype not in ("float32", "bfloat16"):
      raise ValueError(f"unknown critic_dtype {self.critic_dtype!r}: expected float32 or bfloat16")
    if self.critic_atoms < 0 or self.critic_atoms == 1:
      raise ValueError(f"critic_atoms must be 0 (off) or >= 2, got {self.critic_atoms}")
    if not (math.isfinite(self.critic_v_min) and math.isfinite(self.critic_v_max)
            and self.critic_v_min < self.critic_v_max):
      raise ValueError(f"critic_v_min must be below critic_v_max (both finite), got "
                       f"{self.critic_v_min} and {self.critic_v_max}")
    if self.update_unroll <= 0:
      raise ValueError(f"update_unroll must be positive, got {self.update_unroll}")
    if self.method not in METHODS:
      raise ValueError(f"unknown method {self.method!r}: expected one of {', '.join(METHODS)}")
    if self.levels < 2:
      raise ValueError(f"levels must be >= 2 (the HLP over the LLP), got {self.levels}")
    if self.levels > 2 and not self.hyper_hidden:
      raise ValueError("levels > 2 needs a non-empty hyper_hidden (the trunk the level above modulates)")
    if self.modulation not in MODULATIONS:
      raise ValueError(f"unknown modulation {self.modulation!r}: expected one of "
                       f"{', '.join(MODULATIONS)}")
    for i in self.modulate_layers:
      if not 0 <= i < len(self.actor_hidden):
        raise ValueError(f"modulate_layers has {i}, but the actor has hidden layers "
                         f"0..{len(self.actor_hidden) - 1}")
    if not self.actor_hidden or any(w <= 0 for w in self.actor_hidden + self.critic_hidden
                                    + self.hyper_hidden):
      raise ValueError("hidden layer widths must be positive (and the actor needs at least one)")
    return self


@struct.dataclass
class HParams:
  """Traced hyperparameters: arrays, so that ``jax.vmap`` can sweep them in one program."""
  actor_lr: Any
  critic_lr: Any
  gamma: Any
  tau: Any
  expl_noise: Any
  expl_noise_min: Any
  target_noise: Any
  target_noise_clip: Any
  reward_scale: Any
  actor_anchor: Any   # the weight; whether the loss has the anchor's form is static (see ddpg)
  task: Any   # [w_speed, u_x, u_y], see hyperjax.envs.tasks


TRACED_FIELDS = tuple(f.name for f in dataclasses.fields(Config) if f.metadata.get("traced"))

# Presets ----------------------------------------------------------------------------------------
# ``smoke``: seconds on a CPU (tests). ``cpu``: the default without an accelerator. ``paper``: the
# paper's budget and a plain twin-critic DDPG. ``fast``: the default on a GPU, tuned for
# time-to-6000 on the Ant source task (see BENCHMARKS.md for how it was chosen).
PRESETS = {
    "smoke": dict(steps=12_800, num_envs=32, num_eval_envs=10, episode_length=100,
                  eval_every=3_200, warmup_steps=3_200, buffer_size=32_768, batch_size=128,
                  updates_per_step=2, actor_hidden=(64, 64), critic_hidden=(64, 64),
                  hyper_hidden=(64,), n_step=3),
    "cpu": dict(steps=400_000, num_envs=32, num_eval_envs=10, episode_length=1000,
                eval_every=32_000, warmup_steps=10_240, buffer_size=400_000, batch_size=256,
                updates_per_step=2, actor_hidden=(128, 128), critic_hidden=(128, 128),
                hyper_hidden=(128,),
                n_step=3, gamma=0.97, tau=0.01, expl_noise=0.2, policy_delay=2, actor_lr=1e-3,
                critic_lr=1e-3,
                # Each update draws its own batch: on this project's 2-core CPU 9% faster per
                # chunk than presampling when the buffer was written before the updates read it
                # (15.6 s against 17.2 s, the same numbers: XLA's CPU backend copied fewer
                # replay-buffer arrays per iteration), and 3% faster (10.8 s against 11.1 s)
                # since the write comes after the reads and nothing is copied.
                presample=False),
    "paper": dict(steps=3_000_000, num_envs=32, num_eval_envs=10, episode_length=1000,
                  eval_every=64_000, warmup_steps=10_000, buffer_size=1_000_000, batch_size=256,
                  updates_per_step=32, policy_delay=1, n_step=1, obs_norm=False,
                  layer_norm=False, actor_hidden=(400, 300), critic_hidden=(400, 300),
                  hyper_hidden=(400, 300), gamma=0.99, tau=0.005, expl_noise=0.1,
                  actor_lr=1e-3, critic_lr=1e-3),
    # 4096 envs (was 2048 until the sixth GPU session): at 100 s on an H100 it trains 1.9x the
    # env steps per second and ended at 2,332 and 2,312 (f32, bf16 critics) against 1,891 and
    # 1,888 with 2048 envs, 1 seed each (BENCHMARKS.md, "Sixth GPU session"). 16 updates at
    # batch 2048 (was 8 at 8192 until the seventh): 1.11x the env steps per second, twice the
    # gradient steps, and 3,201 against 2,332 at ~100 s on an H100, 1 seed (its "I" variant).
    # Distributional critics (C51, 101 atoms over [-1000, 1000]) and gamma 0.99 (were scalar
    # critics and 0.97 until the eighth): the first run in BENCHMARKS.md to pass 6,000, at 241.5 s
    # and 73.9M env steps on an H200, where the scalar gamma-0.97 preset ended at 3,287, scalar
    # 0.99 at 3,822 and C51 with 0.97 at 5,189 after ~240 s, 1 seed each ("Eighth GPU session").
    # Its budget, 122.88M env steps (30 chunks; was 40.96M), is ~330 s at that run's 365k env
    # steps/s: room past the 73.9M at which it reached 6,000. The flat optimizer (Adam and the
    # Polyak averaging on raveled parameters: the same arithmetic in fewer kernels) since the
    # tenth session: the learner 4.7% faster side by side on an H100 (8.34 -> 7.95 ms per
    # iteration), and its first run, seed 1, passed 6,000 at 279.0 s ("Tenth GPU session").
    # 8192 envs (was 4096 until the eleventh session): an iteration took 12.9 ms on an H200
    # against 11.7 ms (the same session's probe of 4096 envs, same card), so 637k env steps/s
    # against 350k, and its first run (seed 0) passed 6,000 at 143.6 s and 65.7M env steps,
    # where the 4096-env preset's seed 0 needed 241.5 s and 73.9M (1 seed each, H200; "Eleventh
    # GPU session").
    # 16384 envs and chunks of a quarter episode, four staggered groups of eval envs (were 8192
    # envs and whole-episode chunks until the sixteenth GPU session): side by side on one H100,
    # seed 0, it passed 6,000 after 120.2 s (compile included) at 1,023k env steps/s, where 8192
    # envs with the same staggered evaluation needed 159.5 s at 610k, both at 73.9M env steps;
    # seed 1 passed at 139.7 s ("Sixteenth GPU session"). Five more runs on an H200 passed in
    # two (seed 0 after 93.0 s with a warm compile, at 69.8M env steps; seed 1 after 146.2 s, at
    # 106.7M); the other three, all seed 0, ended at 5,580-5,894: runs of one seed differ on a GPU
    # ("Twenty-first GPU session"). The budget stays until a run of several seeds says how many
    # steps all of them need.
    # The final evaluation and the target checks over 256 episodes (were the rows' 16 until the
    # sixty-fourth session): a 16-episode check past 6,000 held 6,000 over 1,024 episodes in two
    # of four runs, reading +129 high on average, where all nine runs that knew 6,000 within
    # 120 s by 256 episodes held it (6,034.8-6,245.7); the 256-episode final evaluation minus
    # the 1,024 averaged -56.5, -1.6 and -30.6 in three sessions' 27 runs. It costs ~0.25 s a
    # check on an H200 (1.56-1.59 s against 1.31-1.35; BENCHMARKS.md, "Fifty-seventh" to
    # "Sixtieth GPU session"). `--final-eval-envs 0` gives the earlier runs' 16-episode rule.
    "fast": dict(steps=122_880_000, num_envs=16_384, num_eval_envs=16, episode_length=1000,
                 eval_every=4_096_000, warmup_steps=204_800, buffer_size=8_388_608,
                 batch_size=2048, updates_per_step=16, policy_delay=2, n_step=3,
                 obs_norm=True, layer_norm=True, actor_hidden=(256, 256),
                 critic_hidden=(512, 512), critic_atoms=101, critic_v_min=-1000.0,
                 critic_v_max=1000.0, gamma=0.99, tau=0.05, expl_noise=0.4,
                 expl_noise_min=0.05, actor_lr=3e-4, critic_lr=3e-4, flat_optimizer=True,
                 final_eval_envs=256),
}


# Transfer uses the pretraining preset with these changes: the paper's 1M-step budget per target
# task needs fewer parallel envs (a chunk holds one 1000-step episode of every env).
TRANSFER_OVERRIDES = {
    "cpu": dict(steps=256_000, eval_every=32_000, num_envs=32, warmup_steps=4_096,
                buffer_size=256_000, updates_per_step=2),
    "paper": dict(steps=1_000_000),
    # The transfer goal runs (BENCHMARKS.md) used scalar critics and gamma 0.97; the pretraining
    # preset's C51 critics and gamma 0.99 are not measured on the target tasks yet.
    # Its final evaluation stays over the rows' 16 episodes, as in every transfer run so far.
    "fast": dict(steps=1_024_000, num_envs=128, eval_every=128_000, warmup_steps=16_384,
                 buffer_size=1_024_000, batch_size=2048, updates_per_step=4, critic_atoms=0,
                 gamma=0.97, final_eval_envs=0),
}


def make_config(preset: str | None = None, **overrides) -> Config:
  """A validated Config from a preset (None: the class defaults) and field overrides."""
  base = {}
  if preset is not None:
    if preset not in PRESETS:
      raise ValueError(f"unknown preset {preset!r}: expected one of {', '.join(PRESETS)}")
    base = dict(PRESETS[preset])
  names = {f.name for f in dataclasses.fields(Config)}
  unknown = sorted(set(overrides) - names)
  if unknown:
    raise ValueError(f"unknown option(s): {', '.join(unknown)}")
  base.update({k: v for k, v in overrides.items() if v is not None})
  return Config(**base).validate()
