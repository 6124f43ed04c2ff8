"""Command line: ``hyperjax pretrain | transfer | figures | render | evaluate`` (also
``python -m hyperjax``).

Every ``Config`` field is an option (``--batch-size`` for ``batch_size``) whose help text is the
field's own ``doc``: one source of truth. Bad input ends in a one-line message and exit code 2,
before anything is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import math
import os
import sys
import typing

from hyperjax.config import METHODS, PRESETS, Config, make_config

DIRECTIONS = ("+x", "-x", "+y", "-y")


class UsageError(ValueError):
  """Bad input from the user: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
  NAME = "hyperjax"   # the error line's prefix (experiments/sweep.py's parser says "sweep")

  def error(self, message):  # one line, exit 2, no usage dump
    sys.stderr.write(f"{self.NAME}: error: {message}\n")
    raise SystemExit(2)


DETERMINISTIC_XLA_FLAG = "--xla_gpu_deterministic_ops=true"
# XLA's Triton GEMMs off: the `fast` preset's programs compiled in 26.4 s instead of 37.0 s and ran
# at 431k instead of 433k env steps/s (H200, 2026-12-13, experiments/compile_probe.py; BENCHMARKS.md,
# "Eighth GPU session"). XLA_FLAGS that name the option already keep the user's setting.
FAST_COMPILE_XLA_FLAG = "--xla_gpu_enable_triton_gemm=false"


def _field_type(field):
  hint = typing.get_type_hints(Config)[field.name]
  origin = typing.get_origin(hint)
  if hint is bool:
    return _parse_bool
  if hint is int:
    return _parse_int
  if hint is float:
    return float
  if origin is tuple:
    return _parse_int_tuple
  return _parse_optional_str


def _parse_bool(text: str) -> bool:
  value = text.strip().lower()
  if value in ("1", "true", "yes", "on"):
    return True
  if value in ("0", "false", "no", "off"):
    return False
  raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _parse_int(text: str) -> int:
  try:
    value = float(text.replace("_", ""))
  except ValueError:
    raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
  if not value.is_integer():
    raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}")
  return int(value)


def _parse_int_tuple(text: str):
  text = text.strip()
  if text in ("", "()", "none"):
    return ()
  try:
    return tuple(int(x) for x in text.replace("x", ",").split(",") if x.strip())
  except ValueError:
    raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def parse_anchor_weights(text: str) -> tuple:
  """transfer's ``--actor-anchor``: one weight or a comma list of distinct ones, each >= 0."""
  weights = []
  for item in text.split(","):
    try:
      w = float(item) + 0.0   # -0 is 0: one label (METHOD) for both
    except ValueError:
      raise argparse.ArgumentTypeError(f"expected weights >= 0, comma-separated, got {text!r}") \
          from None
    if not (w >= 0 and math.isfinite(w)):
      raise argparse.ArgumentTypeError(f"anchor weights must be finite and >= 0, got {item!r}")
    if f"{w:g}" in [f"{x:g}" for x in weights]:   # the runs' labels, METHOD-anchorW, must differ
      raise argparse.ArgumentTypeError(f"anchor weight {w:g} is listed twice in {text!r}")
    weights.append(w)
  return tuple(weights)


def _parse_optional_str(text: str):
  return None if text.strip().lower() in ("none", "any", "source") else text


def _add_config_options(parser, skip=()):
  group = parser.add_argument_group("config (every field; default: the preset's value, else the "
                                    "one shown)")
  for field in dataclasses.fields(Config):
    if field.name in skip:
      continue
    flag = "--" + field.name.replace("_", "-")
    default = field.default
    shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
    group.add_argument(flag, dest=field.name, type=_field_type(field), default=None,
                       metavar=field.type if isinstance(field.type, str) else None,
                       help=f"{field.metadata['doc']} (default: {shown})")


def _config_overrides(args, skip=()) -> dict:
  return {f.name: getattr(args, f.name) for f in dataclasses.fields(Config)
          if f.name not in skip and getattr(args, f.name, None) is not None}


def _add_run_options(parser, presets: str, seeds_help: str) -> None:
  """Options shared by ``pretrain`` and ``transfer``."""
  parser.add_argument("--preset", default=None,
                      help=f"one of {presets} (default: fast with an accelerator, else cpu)")
  parser.add_argument("--seeds", type=_parse_int, default=1, help=seeds_help)
  parser.add_argument("--steps", type=_parse_int, default=None,
                      help="env steps per run (default: the preset's)")
  parser.add_argument("--out", default=None, help="run directory (default: a new one under runs/)")
  parser.add_argument("--force", action="store_true", help="write into an existing --out directory")
  parser.add_argument("--quiet", action="store_true", help="no progress lines")
  parser.add_argument("--resume", default=None, metavar="RUN_DIR",
                      help="carry on a killed run from its newest checkpoint (other options are "
                      "ignored)")
  parser.add_argument("--ckpt-every", type=_parse_int, default=None,
                      help="checkpoint the whole training state every N chunks, 0: never "
                      "(default: 5)")
  parser.add_argument("--time-limit", type=float, default=None,
                      help="stop after the chunk that ends past this many seconds, counted by "
                      "pretrain from its compile's start and by transfer from each method's start "
                      "(its programs are compiled beforehand); the process's start-up, the rest "
                      "of that chunk and the final evaluation come on top (default: none)")
  parser.add_argument("--target-return", type=float, default=None, metavar="R",
                      help="stop after the first evaluation whose return, averaged over the "
                      "program's runs, reaches R, e.g. 6000, the paper's solve threshold (the "
                      "final evaluation still runs; with --final-eval-envs N an evaluation "
                      "reaching R is first checked over those N episodes; default: none)")
  parser.add_argument("--target-check", type=float, default=None, metavar="D",
                      help="with --target-return: after an evaluation within D of R, evaluate "
                      "the params at that chunk's end at once and stop if they reach R (a "
                      "chunk's evaluation scores params one eval episode old; each check costs "
                      "one eval episode and changes nothing else; e.g. 1000 for R=6000 on Ant; "
                      "default: no checks)")
  parser.add_argument("--compile-cache", default=None, metavar="DIR",
                      help="keep compiled programs in DIR (JAX's persistent compilation cache) "
                      "so that a repeated run, a resume or the next direction skips most of its "
                      "compile (on an H200, 12.1-12.4 s instead of 28-40 s for the fast preset); "
                      "'off': none (default: $HYPERJAX_COMPILE_CACHE, else JAX's own "
                      "$JAX_COMPILATION_CACHE_DIR, else $XDG_CACHE_HOME/hyperjax/jax, "
                      "~/.cache/hyperjax/jax without it)")
  parser.add_argument("--deterministic", action="store_true",
                      help="bitwise-reproducible runs on a GPU: adds "
                      f"{DETERMINISTIC_XLA_FLAG} to XLA_FLAGS (same seed and config, same params;"
                      " without it GPU runs differ in the last bits and then diverge; it made"
                      " the fast preset's chunks 1.73x as long on an H100)")


def build_parser() -> argparse.ArgumentParser:
  parser = _Parser(prog="hyperjax", description="Hyper-archical RL: pretrain an LLP with twin-critic "
                   "DDPG on the Ant source task, transfer with a hypernetwork HLP.")
  sub = parser.add_subparsers(dest="command", metavar="{pretrain,transfer,figures,render,evaluate}",
                              parser_class=_Parser)
  sub.required = True
  presets = ", ".join(PRESETS)

  p = sub.add_parser("pretrain", help="pretrain the LLP on the source task (speed in any direction)",
                     description="Pretrain the LLP with twin-critic DDPG; writes a run directory "
                     "with config.json, metrics.csv, TensorBoard files and llp/ (orbax).")
  _add_run_options(p, presets, seeds_help="seeds vmapped as one program (default: 1)")
  p.add_argument("--trace-cache", default=None, metavar="DIR",
                 help="keep the traced programs in DIR (jax.export; needs the flatbuffers "
                 "package), so that a repeated run with the same config, code and packages "
                 "skips tracing as well as, with --compile-cache, compiling (default: none)")
  _add_config_options(p, skip=("steps", "method"))

  t = sub.add_parser("transfer", help="train an HLP (or a baseline) on target directions",
                     description="Transfer a pretrained LLP to target directions with the HLP, "
                     "fine-tuning, scratch or zero-shot; one compiled program per method.")
  t.add_argument("--dir", default=None, dest="dirs",
                 help="target direction(s): +x, -x, +y, -y, degrees, a comma list, or all")
  t.add_argument("--method", default="hlp", help=f"one of {', '.join(METHODS)}, a comma list, or all")
  t.add_argument("--llp", default=None,
                 help="pretrain run directory, or a .tgz, .tar.gz or .tar archive holding one "
                 "(such as the committed docs/gpu-*/pre.tgz), unpacked into the transfer's run "
                 "directory as llp_run/ (default: the newest run under runs/)")
  _add_run_options(t, presets, seeds_help="seeds per direction (default: 1)")
  t.add_argument("--actor-anchor", type=parse_anchor_weights, default=None, dest="actor_anchors",
                 metavar="W[,W...]",
                 help="hlp and finetune: weight of TD3+BC's behaviour-cloning term toward the "
                 "frozen LLP's action (-Q / mean|Q| + W * mean((a - a_LLP)^2)); 0: off, the "
                 "paper's loss (default). A comma list trains every weight in the same program, "
                 "each labelled METHOD-anchorW (0: METHOD)")
  _add_config_options(t, skip=("steps", "method", "direction", "actor_anchor"))

  f = sub.add_parser("figures", help="Figure 2, Figure 3 and the results table from runs",
                     description="Figure 2 (pretraining), Figure 3 (transfer) and results table.")
  f.add_argument("--runs", nargs="*", default=None,
                 help="run directories, folders of runs, or .tgz, .tar.gz or .tar archives of "
                 "runs such as the GPU sessions' committed docs/gpu-*/*.tgz (default: all under "
                 "runs/)")
  f.add_argument("--out", default=os.path.join("runs", "figures"), help="output folder (default: runs/figures)")
  from hyperjax.figures import BASELINE_HELP
  f.add_argument("--baseline", default=None, metavar="METHOD", help=BASELINE_HELP)

  r = sub.add_parser("render", help="video and top-down trajectory of one episode of a trained policy")
  r.add_argument("--run", required=True, help="pretrain or transfer run directory, or a .tgz, "
                 ".tar.gz or .tar archive of a pretrain run (with --out)")
  r.add_argument("--dir", default=None, help="target direction (default: the run's own)")
  r.add_argument("--out", default=None, help="output folder (default: the run directory)")
  r.add_argument("--method", default=None, help="method to render from a transfer run (default: its first)")
  r.add_argument("--seed-index", type=_parse_int, default=0, help="which seed of the run (default: 0)")
  r.add_argument("--steps", type=_parse_int, default=None, help="episode steps to render (default: the run's episode length)")
  r.add_argument("--frame-every", type=_parse_int, default=1, metavar="K",
                 help="keep every K-th state (and the last), played at real speed: a smaller "
                 "video (default: 1, every state)")
  r.add_argument("--width", type=_parse_int, default=None,
                 help="Ant frame width in pixels, height 3/4 of it (default: 640 for MP4, 320 "
                 "for GIF)")

  e = sub.add_parser("evaluate", help="score a trained policy with many deterministic episodes",
                     description="Mean return (and its standard error, min, max, episode "
                     "length, speed, task velocity) of a pretrain or transfer run's policy over "
                     "--episodes deterministic episodes, from initial states drawn with "
                     "--episode-seed: the same states for every policy scored.")
  e.add_argument("--run", required=True, nargs="+", metavar="RUN",
                 help="pretrain or transfer run directories, or .tgz, .tar.gz or .tar archives "
                 "of pretrain runs (several: a line each; runs alike but for their seed share "
                 "one compiled program)")
  e.add_argument("--dir", default=None, help="target direction (default: the run's own)")
  e.add_argument("--method", default=None,
                 help="method to score from a transfer run (default: its first)")
  e.add_argument("--seed-index", default="0", metavar="I|all",
                 help="which seed of the run, or all (default: 0)")
  e.add_argument("--episodes", type=_parse_int, default=None,
                 help="episodes per policy, one vmapped program (default: 256)")
  e.add_argument("--run-states", action="store_true",
                 help="a pretrain run: its final evaluation's initial states (its own eval "
                 "envs' first states, its num_eval_envs episodes; with final_eval_envs N the N "
                 "of --episodes N): its final evaluation again on the CPU (on a GPU "
                 "evaluate's program rounds otherwise: near it, not equal)")
  e.add_argument("--episode-seed", type=_parse_int, default=0,
                 help="seed of the episodes' initial states (default: 0)")
  e.add_argument("--steps", type=_parse_int, default=None,
                 help="episode steps (default: the run's episode length)")
  e.add_argument("--precision", default="default",
                 help="default, or highest: the policy and the env step with float32 dots "
                 "(default: default)")
  e.add_argument("--json", default=None, help="also write the summaries and every episode's "
                 "return and length here")
  return parser


def has_accelerator() -> bool:
  import jax
  return jax.default_backend() != "cpu"


def default_preset(preset, log=print) -> str:
  if preset is not None:
    if preset not in PRESETS:
      raise UsageError(f"unknown preset {preset!r}: expected one of {', '.join(PRESETS)}")
    return preset
  if has_accelerator():
    return "fast"
  log("hyperjax: no accelerator found: using the embedded CPU preset 'cpu' "
      "(pass --preset to choose another)")
  return "cpu"


def _attach_dash_directions(argv):
  """``--dir -x`` as ``--dir=-x``: argparse would take a value that starts with '-' (and is not a
  number) for an unknown option and fail with "expected one argument"."""
  out, i = [], 0
  while i < len(argv):
    token = argv[i]
    if (token.startswith("--dir") and "--direction".startswith(token) and i + 1 < len(argv)
        and argv[i + 1].startswith("-") and not argv[i + 1].startswith("--")):
      out.append(f"{token}={argv[i + 1]}")
      i += 2
    else:
      out.append(token)
      i += 1
  return out


def compile_cache_dir(arg: str | None, environ=os.environ) -> str | None:
  """Where JAX's persistent compilation cache goes: ``--compile-cache``, else
  $HYPERJAX_COMPILE_CACHE, else None where $JAX_COMPILATION_CACHE_DIR is set (JAX's own setting
  stands), else $XDG_CACHE_HOME/hyperjax/jax (~/.cache/hyperjax/jax). 'off': none."""
  for value in (arg, environ.get("HYPERJAX_COMPILE_CACHE")):
    if value:
      return value
  if environ.get("JAX_COMPILATION_CACHE_DIR"):
    return None
  base = environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
  return os.path.join(base, "hyperjax", "jax")


def _check_cache_dir(option: str, path: str) -> str:
  """``path`` made absolute; a UsageError where it is a file or cannot be created (nothing is
  written here: the cache creates it when it stores its first program)."""
  path = os.path.abspath(os.path.expanduser(path))
  if os.path.exists(path) and not os.path.isdir(path):
    raise UsageError(f"{option} {path} exists and is not a directory")
  existing = path   # the nearest folder that exists: the rest is created under it
  while not os.path.exists(existing):
    existing = os.path.dirname(existing)
  if not os.path.isdir(existing) or not os.access(existing, os.W_OK | os.X_OK):
    raise UsageError(f"{option} {path} cannot be created: {existing} is not a writable folder")
  return path


def _use_compile_cache(path: str | None) -> None:
  """Points JAX's persistent compilation cache at ``path`` (None: leave JAX's own setting;
  'off': no cache at all).

  Only the setting: JAX creates the folder when it stores its first program, which happens after
  the input has been checked, so bad input still writes nothing. It must come before the first
  compile of the process (JAX reads it once)."""
  if not path:
    return
  import jax
  if path == "off":
    try:
      jax.config.update("jax_enable_compilation_cache", False)
    except (AttributeError, ValueError):   # a jax without the switch: at least set no folder
      pass
    return
  jax.config.update("jax_compilation_cache_dir", _check_cache_dir("--compile-cache", path))


def use_default_xla_flags() -> None:
  """Adds ``FAST_COMPILE_XLA_FLAG`` to XLA_FLAGS unless they set the option already. XLA reads
  XLA_FLAGS when its backend starts (the first computation), so this must come before that;
  CPU runs ignore the option."""
  flags = os.environ.get("XLA_FLAGS", "").split()
  name = FAST_COMPILE_XLA_FLAG.split("=")[0]
  if not any(f == name or f.startswith(name + "=") for f in flags):
    os.environ["XLA_FLAGS"] = " ".join(flags + [FAST_COMPILE_XLA_FLAG])


def _use_deterministic_ops() -> None:
  """Adds XLA's deterministic-ops flag to XLA_FLAGS. XLA reads it when the GPU backend starts,
  so this must come before the first computation of the process (nothing has run by here)."""
  flags = os.environ.get("XLA_FLAGS", "").split()
  if DETERMINISTIC_XLA_FLAG not in flags:
    os.environ["XLA_FLAGS"] = " ".join(flags + [DETERMINISTIC_XLA_FLAG])


def main(argv=None) -> int:
  parser = build_parser()
  args = parser.parse_args(_attach_dash_directions(sys.argv[1:] if argv is None else list(argv)))
  try:
    limit = getattr(args, "time_limit", None)
    if limit is not None and not (limit > 0 and limit < float("inf")):
      raise UsageError(f"--time-limit must be a positive number of seconds, got {limit}")
    target = getattr(args, "target_return", None)
    if target is not None and not math.isfinite(target):
      raise UsageError(f"--target-return must be a finite number, got {target}")
    check = getattr(args, "target_check", None)
    if check is not None and target is None:
      raise UsageError("--target-check needs --target-return: it checks the params against "
                       "that target")
    if check is not None and not (check >= 0 and math.isfinite(check)):
      raise UsageError(f"--target-check must be a finite number >= 0, got {check}")
    if args.command in ("pretrain", "transfer", "evaluate"):
      _use_compile_cache(compile_cache_dir(getattr(args, "compile_cache", None)))
      use_default_xla_flags()
    if args.command in ("pretrain", "transfer"):
      if getattr(args, "trace_cache", None):
        args.trace_cache = _check_cache_dir("--trace-cache", args.trace_cache)
      if getattr(args, "deterministic", False):
        _use_deterministic_ops()
      from hyperjax.sharding import maybe_initialize_distributed
      maybe_initialize_distributed()
    if args.command == "pretrain":
      from hyperjax.commands import pretrain
      pretrain(args)
    elif args.command == "transfer":
      from hyperjax.commands import transfer
      transfer(args)
    elif args.command == "figures":
      from hyperjax.figures import make_figures
      for path in make_figures(args.runs, args.out, baseline=args.baseline):
        print(path)
    elif args.command == "render":
      from hyperjax.render import render_command
      render_command(args)
    elif args.command == "evaluate":
      from hyperjax.evaluate import evaluate_command
      evaluate_command(args)
  except (UsageError, ValueError) as e:
    sys.stderr.write(f"hyperjax: error: {e}\n")
    return 2
  except OSError as e:   # a file-system failure while running (disk full, permissions): one line
    what = f"{e.strerror}: {e.filename}" if e.strerror and e.filename else str(e)
    sys.stderr.write(f"hyperjax: error: {what}\n")
    return 1
  except KeyboardInterrupt:
    sys.stderr.write("hyperjax: interrupted\n")
    return 130
  except Exception as e:  # pylint: disable=broad-except
    from hyperjax.runner import NonFiniteError
    if isinstance(e, NonFiniteError):
      sys.stderr.write(f"hyperjax: error: {e}\n")
      return 3
    raise
  return 0


if __name__ == "__main__":
  sys.exit(main())
