"""What ``hyperjax pretrain`` and ``hyperjax transfer`` do: validate everything first, then make
the run directory, run the trainer through the host loop, save params with orbax."""

from __future__ import annotations

import dataclasses
import glob
import json
import os
import time
import warnings

import jax
import numpy as np

from hyperjax import checkpoint, runio
from hyperjax.cli import DIRECTIONS, UsageError, _config_overrides, default_preset
from hyperjax.config import (ANCHORED_METHODS, METHODS, PAPER_METHODS, TRANSFER_OVERRIDES, Config,
                             make_config)
from hyperjax.envs import direction_label, make_env, parse_direction, task_label

# The target env must give the LLP the observation it was trained on. Not task_set: transfer's
# tasks are fixed directions (task_set "any").
INHERITED_FROM_LLP = ("env", "contact_forces", "episode_length", "actor_hidden", "obs_norm",
                      "layer_norm", "observe_task")


def build_env(cfg):
  options = {"contact_forces": cfg.contact_forces} if cfg.env == "ant" else {}
  with warnings.catch_warnings():   # brax's "not actively maintained" notice: noise on stderr
    warnings.filterwarnings("ignore", message="Brax System", category=UserWarning)
    return make_env(cfg.env, cfg.direction, cfg.episode_length, task_set=cfg.task_set,
                    observe_task=cfg.observe_task, **options)


# More seeds than this in one program is a typo (1e20), not a run: each seed has its own envs and
# replay buffer, and listing the seeds alone would take the machine's memory and hang.
MAX_SEEDS = 2 ** 16


def check_seeds(n: int) -> None:
  if n <= 0:
    raise UsageError(f"--seeds must be positive, got {n}")
  if n > MAX_SEEDS:
    raise UsageError(f"--seeds {n} is more than one program can hold (at most {MAX_SEEDS}: each "
                     "seed has its own envs and replay buffer)")


def _keys(seeds):
  try:
    return jax.numpy.stack([jax.random.PRNGKey(s) for s in seeds])
  except OverflowError:
    raise UsageError(f"seeds {seeds[0]}..{seeds[-1]} do not fit in a 64-bit integer") from None


def pretrain(args) -> str:
  """Runs LLP pretraining; returns the run directory."""
  from hyperjax.ddpg import make_actor_policy
  from hyperjax.runner import run_training, stack_hparams
  if getattr(args, "resume", None):
    run_dir, meta = _resume_meta(args.resume, "pretrain")
    cfg, preset, seeds = Config.from_dict(meta["config"]), meta["preset"], meta["seeds"]
    if os.path.isdir(os.path.join(run_dir, "llp")):
      raise UsageError(f"{run_dir} is already complete (it has llp/); nothing to resume")
    env, keys = build_env(cfg), _keys(seeds)
  else:
    check_seeds(args.seeds)
    preset = default_preset(args.preset)
    overrides = _config_overrides(args, skip=("steps", "method"))
    cfg = make_config(preset, steps=args.steps, **overrides)
    if cfg.actor_anchor > 0:
      raise UsageError("--actor-anchor keeps a transfer's action near its frozen LLP's: "
                       "pretraining has no LLP (use it with transfer --method hlp or finetune)")
    env = build_env(cfg)
    seeds = [cfg.seed + i for i in range(args.seeds)]
    keys = _keys(seeds)   # a bad seed fails here, before the run directory exists
    run_dir = runio.new_run_dir("pretrain", args.out, args.force)
    runio.write_config(run_dir, "pretrain", cfg, preset=preset, seeds=seeds,
                       stopping=_stopping(args))
  policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                             cfg.layer_norm)
  hp = cfg.hparams()
  labels = [dict(method="pretrain", direction=task_label(cfg.direction, cfg.task_set), seed=s)
            for s in seeds]
  trace_cache = None
  if getattr(args, "trace_cache", None):
    from hyperjax.tracecache import Cache
    trace_cache = Cache(args.trace_cache)
  writer = runio.MetricsWriter(run_dir)
  print(f"[pretrain] run directory {run_dir} (preset {preset}, {cfg.env}, "
        f"{len(seeds)} seed(s), device {jax.devices()[0].device_kind})")
  try:
    result = run_training(cfg, env, policy, keys, stack_hparams([hp] * len(seeds)), {},
                          labels, writer=writer, quiet=args.quiet, title="pretrain",
                          time_limit_s=args.time_limit, target_return=args.target_return,
                          target_check=args.target_check, ckpt_dir=os.path.join(run_dir, "ckpt"),
                          ckpt_every=_ckpt_every(args), resume=bool(getattr(args, "resume", None)),
                          trace_cache=trace_cache)
  finally:
    writer.close()
  checkpoint.save_tree(os.path.join(run_dir, "llp"), checkpoint.llp_tree(result.state.learner))
  print(f"[pretrain] wrote {run_dir}/llp (LLP params + observation statistics), "
        f"{run_dir}/metrics.csv; wall {result.wall_s:.1f}s (compile {result.compile_s:.1f}s)")
  return run_dir


def method_label(cfg) -> str:
  """The method's name in metrics.csv, figures and tables: variants say what differs."""
  if cfg.method != "hlp":
    return cfg.method
  parts = ["hlp"]
  if cfg.modulation != "hadamard":
    parts.append(cfg.modulation)
  if cfg.modulate_layers:
    parts.append("L" + "".join(map(str, cfg.modulate_layers)))
  if cfg.levels > 2:
    parts.append(f"depth{cfg.levels}")
  return "-".join(parts)


def run_groups(cfg, anchors=None) -> list[tuple[str, float]]:
  """(label, anchor weight) of each group of runs one method's program trains, in batch order:
  one group per weight of transfer's ``--actor-anchor`` list for a trained method (labelled
  ``METHOD-anchorW``, weight 0 plain ``METHOD``: the paper's loss), else one group."""
  label = method_label(cfg)
  if not anchors or cfg.method not in ANCHORED_METHODS:
    return [(label, cfg.actor_anchor)]
  return [(f"{label}-anchor{w:g}" if w > 0 else label, float(w)) for w in anchors]


def _stopping(args) -> dict:
  """The options that decide where a run stops, for its config.json (repeating a run stopped at
  a target or a time limit needs them; ``None`` is off)."""
  return dict(time_limit_s=args.time_limit, target_return=args.target_return,
              target_check=args.target_check)


def _ckpt_every(args) -> int:
  every = getattr(args, "ckpt_every", None)
  every = 5 if every is None else every
  if every < 0:
    raise UsageError(f"--ckpt-every must be >= 0, got {every}")
  return every


def _resume_meta(run_dir: str, kind: str):
  """The run directory and its config.json for ``--resume``; one-line errors otherwise."""
  if not os.path.isdir(run_dir) or not os.path.isfile(os.path.join(run_dir, "config.json")):
    raise UsageError(f"cannot resume {run_dir}: not a run directory (no config.json)")
  try:
    meta = runio.read_config(run_dir)
  except (OSError, ValueError) as e:
    raise UsageError(f"cannot resume {run_dir}: config.json is unreadable ({e})") from None
  if meta.get("kind") != kind:
    raise UsageError(f"cannot resume {run_dir} with `{kind}`: it is a {meta.get('kind')} run")
  if not os.path.isfile(os.path.join(run_dir, "metrics.csv")):
    with open(os.path.join(run_dir, "metrics.csv"), "w") as f:
      f.write(",".join(runio.METRIC_COLUMNS) + "\n")
  return run_dir, meta


def newest_pretrain_run(root: str = "runs") -> str:
  candidates = []
  for cfg_path in glob.glob(os.path.join(root, "*", "config.json")):
    run = os.path.dirname(cfg_path)
    try:
      if runio.read_config(run).get("kind") == "pretrain" and os.path.isdir(os.path.join(run, "llp")):
        candidates.append((os.path.getmtime(cfg_path), run))
    except (OSError, ValueError):
      continue
  if not candidates:
    raise UsageError(f"no pretrained LLP found under {root}/: run `make pretrain` first "
                     f"(or pass LLP=<run dir>)")
  return max(candidates)[1]


def parse_dirs(text: str) -> list[str]:
  if text is None or not str(text).strip():
    raise UsageError("--dir is required: +x, -x, +y, -y, degrees, a comma list, or all")
  if text.strip().lower() == "all":
    return list(DIRECTIONS)
  dirs = [d.strip() for d in text.split(",")]
  angles = [parse_direction(d) for d in dirs]   # ValueError names the valid forms
  labels = [direction_label(d) for d in dirs]
  # One direction named twice trains the same runs twice: "180" is "-x", "400" is "40".
  seen = {}
  for given, label, angle in zip(dirs, labels, angles):
    key = round(angle % 360.0, 9) % 360.0
    if key in seen:
      first, first_label = seen[key]
      raise UsageError(f"--dir {text!r} names {label} twice" if given.lower() == first.lower()
                       else f"--dir {text!r} names one direction twice: {given} is {first_label}")
    seen[key] = given, label
  return labels


def check_anchored(methods: list[str], anchors) -> list[str]:
  """The methods that transfer's ``--actor-anchor`` weights leave plain (it keeps the action
  near one frozen LLP's: hlp and finetune only); a one-line error if that is every method."""
  if not anchors or max(anchors) <= 0:
    return []
  plain = [m for m in methods if m not in ANCHORED_METHODS]
  if len(plain) == len(methods):
    raise UsageError(f"--actor-anchor keeps the action near the frozen LLP's: it applies to the "
                     f"methods {' and '.join(ANCHORED_METHODS)}, not {', '.join(plain)}")
  return plain


def parse_methods(text: str) -> list[str]:
  if text.strip().lower() == "all":
    return list(PAPER_METHODS)
  methods = [m.strip() for m in text.split(",")]
  for m in methods:
    if m not in METHODS:
      raise UsageError(f"unknown method {m!r}: expected one of {', '.join(METHODS)}, or all")
  _refuse_repeats("--method", text, methods)
  return methods


def _refuse_repeats(option: str, text: str, items: list[str]) -> None:
  """Two runs with one label would write the same rows and params: a one-line error instead."""
  for i, item in enumerate(items):
    if item in items[:i]:
      raise UsageError(f"{option} {text!r} names {item} twice")


def transfer(args) -> str:
  """Runs each method on every (direction, seed) as one vmapped program; returns the run dir."""
  from hyperjax.runner import PROGRAMS, Compiler, run_training, stack_hparams
  from hyperjax.transfer import check_llp_fits, llp_index, make_policy
  t_start = time.perf_counter()
  resume = getattr(args, "resume", None)
  if resume:
    run_dir, meta = _resume_meta(resume, "transfer")
    dirs, methods, seeds, preset = meta["directions"], meta["methods"], meta["seeds"], meta["preset"]
    anchors = meta.get("anchors")
    unanchored = check_anchored(methods, anchors)
    llp_dir, archive = runio.find_llp(run_dir, meta["llp"]), None
    llp_cfg, frozen_all = checkpoint.load_llp(llp_dir)
    cfgs = {m: Config.from_dict(c) for m, c in meta["configs"].items()}
    cfg0 = cfgs[methods[0]]
    env = build_env(cfg0)
  else:
    check_seeds(args.seeds)
    dirs = parse_dirs(args.dirs)
    methods = parse_methods(args.method)
    anchors = getattr(args, "actor_anchors", None)
    unanchored = check_anchored(methods, anchors)   # before the LLP loads
    llp_dir = args.llp or newest_pretrain_run()
    archive = llp_dir if runio.is_archive(llp_dir) else None
    if archive:
      llp_dir = runio.unpack_llp_archive(archive)
    elif os.path.isfile(llp_dir):
      raise UsageError(f"--llp {llp_dir} is a file: pass a pretrain run directory or an archive "
                       f"of one ({', '.join(runio.ARCHIVE_SUFFIXES)})")
    llp_cfg, frozen_all = checkpoint.load_llp(llp_dir)
    preset = default_preset(args.preset)
    overrides = _config_overrides(args, skip=("steps", "method", "direction"))
    inherited = {k: getattr(llp_cfg, k) for k in INHERITED_FROM_LLP if k not in overrides}
    clash = [k for k in INHERITED_FROM_LLP if k in overrides and overrides[k] != getattr(llp_cfg, k)]
    if clash:
      raise UsageError(f"{', '.join(clash)} must match the LLP's ({llp_dir}); drop the option")
    base = dict(TRANSFER_OVERRIDES.get(preset, {}), **inherited)
    base.update(overrides)
    if args.steps is not None:
      base["steps"] = args.steps
    # The program has the anchor's loss if any weight is > 0; each run its weight.
    cfgs = {m: make_config(preset, method=m, direction=dirs[0], **base,
                           **({"actor_anchor": max(anchors)} if anchors and m not in unanchored
                              else {}))
            for m in methods}
    cfg0 = cfgs[methods[0]]
    env = build_env(cfg0)
  check_llp_fits(llp_cfg, frozen_all, env.observation_size, env.action_size)
  n_llp = jax.tree.leaves(frozen_all)[0].shape[0]
  if "mixture" in methods and n_llp < 2:
    raise UsageError(f"--method mixture needs an LLP run with >= 2 seeds; {llp_dir} has 1 "
                     f"(pretrain with --seeds 2 or more)")
  ckpt_every = _ckpt_every(args)
  if not resume:
    seeds = [cfg0.seed + i for i in range(args.seeds)]
    _keys(seeds)   # a bad seed fails here, before the run directory exists
    run_dir = runio.new_run_dir("transfer", args.out, args.force)
    if archive:   # the run keeps the LLP it trains over
      llp_dir = runio.adopt_llp(llp_dir, run_dir)
    runio.write_config(run_dir, "transfer", cfg0, preset=preset, seeds=seeds, directions=dirs,
                       methods=methods, llp=os.path.abspath(llp_dir),
                       configs={m: c.to_dict() for m, c in cfgs.items()},
                       anchors=list(anchors) if anchors else None, stopping=_stopping(args),
                       **({"llp_archive": os.path.abspath(archive)} if archive else {}))
  batch = [(d, s) for d in dirs for s in seeds]
  writer = runio.MetricsWriter(run_dir)
  weights = f", actor anchor weights {', '.join(f'{w:g}' for w in anchors)}" if anchors else ""
  unpacked = f" (unpacked from {archive})" if archive else ""
  print(f"[transfer] run directory {run_dir}: LLP {llp_dir}{unpacked}, directions "
        f"{', '.join(dirs)}, methods {', '.join(methods)}, {len(seeds)} seed(s) (preset {preset})"
        f"{weights}")
  if unanchored:
    print(f"[transfer] --actor-anchor applies to {' and '.join(ANCHORED_METHODS)}: "
          f"{', '.join(unanchored)} run{'s' if len(unanchored) == 1 else ''} without it")
  done_path = os.path.join(run_dir, "methods_done.json")
  done = json.load(open(done_path)) if resume and os.path.isfile(done_path) else {}
  pending = [m for m in methods if m not in done]
  if resume:
    if not pending:
      raise UsageError(f"{run_dir} is already complete; nothing to resume")
    if checkpoint.latest_state(os.path.join(run_dir, "ckpt", pending[0])) is None:
      # killed before the method's first checkpoint: redo it
      writer.truncate(max(done.values(), default=len(",".join(runio.METRIC_COLUMNS)) + 1))
  specs, groups = {}, {}
  for method in pending:
    cfg = cfgs[method]
    policy = make_policy(cfg, llp_cfg, env.observation_size, env.action_size, n_llp)
    # One program per method: every (anchor weight, direction, seed), in that order; the weights
    # share the seeds' keys and LLPs, so they differ only in the weight.
    groups[method] = run_groups(cfg, anchors)
    runs = [(label, w, d, s) for label, w in groups[method] for d, s in batch]
    method_frozen = jax.tree.map(lambda x: x[np.array([llp_index(s, n_llp) for *_, s in runs])],
                                 frozen_all)
    if method == "mixture":   # every LLP seed of the pretrain run, for every batch element
      method_frozen = {"llps": jax.tree.map(
          lambda x: np.broadcast_to(x, (len(runs),) + x.shape), frozen_all)}
    hps = stack_hparams([dataclasses.replace(cfg, direction=d, actor_anchor=w).hparams()
                         for _, w, d, _ in runs])
    labels = [dict(method=label, direction=d, seed=s) for label, _, d, s in runs]
    specs[method] = (cfg, policy, _keys([s for *_, s in runs]), hps, method_frozen, labels)
  try:
    # Every method's programs compile at once, before the first method runs, concurrently (see
    # runner.Compiler): several methods take about one method's compile time.
    compiler = Compiler()
    programs = {m: compiler.add(specs[m][0], env, *specs[m][1:5],
                                names=PROGRAMS if m != "zeroshot" else ("init", "evaluate"))
                for m in pending}
    compiler.finish()
    print(f"[transfer] compiled the programs of {', '.join(pending)} together in "
          f"{programs[pending[0]].compile_s:.1f}s (tracing included)")
    for method in pending:
      cfg, policy, keys, hps, method_frozen, labels = specs[method]
      if method == "zeroshot":
        _zeroshot(cfg, programs[method], labels, writer)
      else:
        result = run_training(cfg, env, policy, keys, hps, method_frozen, labels, writer=writer,
                              quiet=args.quiet, title=method, time_limit_s=args.time_limit,
                              target_return=args.target_return,
                              target_check=args.target_check,
                              ckpt_dir=os.path.join(run_dir, "ckpt", method),
                              ckpt_every=ckpt_every, resume=bool(resume),
                              programs=programs.pop(method))
        stats = result.state.learner.obs_stats
        stats = {"mean": stats.mean, "var": stats.var, "count": stats.count}
        for g, (label, _) in enumerate(groups[method]):   # each label: its (direction, seed)s
          part = lambda tree: jax.tree.map(lambda x: x[g * len(batch):(g + 1) * len(batch)], tree)
          checkpoint.save_tree(os.path.join(run_dir, label), part(result.state.learner.policy))
          checkpoint.save_tree(os.path.join(run_dir, f"{label}-obs_stats"), part(stats))
      done[method] = writer.size()
      with open(done_path + ".tmp", "w") as f:
        json.dump(done, f)
      os.replace(done_path + ".tmp", done_path)
  finally:
    writer.close()
  print(f"[transfer] wrote {run_dir}/metrics.csv and params of {', '.join(methods)}; "
        f"{time.perf_counter() - t_start:.1f}s in all")
  return run_dir


def _zeroshot(cfg, programs, labels, writer):
  """The frozen LLP evaluated only: one row at the start and one at the end of the budget."""
  from hyperjax.runner import _rows
  from hyperjax.train import eval_env_steps
  t0 = time.perf_counter()
  keys, hps, frozen = programs.keys, programs.hparams, programs.frozen
  state = programs.compiled["init"](keys, hps, frozen)
  metrics = jax.device_get(programs.compiled["evaluate"](state, hps, frozen))
  wall = time.perf_counter() - t0
  steps = eval_env_steps(cfg)
  writer.write(_rows(labels, metrics, 0, wall) + _rows(labels, metrics, steps[-1], wall))
  ret = np.asarray(metrics["eval_return"])
  print(f"[zeroshot] eval return {ret.mean():.1f} (min {ret.min():.1f}, max {ret.max():.1f} over "
        f"{len(labels)})")
