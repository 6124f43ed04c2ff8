"""Hyperparameter sweep: a grid x seeds, each group of static settings as ONE vmapped program.

Traced fields (learning rates, noise, tau, gamma, reward scale) are vmapped over; static fields
(batch size, n-step, widths, ...) change the compiled program, so each static combination is its
own program. Writes ``sweep.csv`` (one row per grid point and seed, final eval return) and
``sweep.md`` (grid points ranked by mean final eval return, each with its difference from the
best and a 95% interval of it, paired by seed) into the output folder.

  python experiments/sweep.py --preset smoke --env point --grid actor_lr=1e-4,1e-3 tau=0.005,0.05 --seeds 2
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import numpy as np

from hyperjax import cli, runio
from hyperjax.commands import build_env, check_seeds
from hyperjax.config import TRACED_FIELDS, Config, make_config
from hyperjax.ddpg import make_actor_policy
from hyperjax.runner import run_training, stack_hparams

DEFAULT_GRID = ["actor_lr=1e-4,3e-4,1e-3", "expl_noise=0.1,0.3"]


def _parse_value(field, text):
  """One grid value, parsed as the CLI parses the field's option (``hyperjax.cli``): a bool must
  be true/false (or 1/0, yes/no, on/off), an int an integer, a tuple field's value ``256x256``."""
  parse = cli._field_type(field)
  if parse is float:
    try:
      return float(text)
    except ValueError:
      raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
  return parse(text)


def parse_grid(items):
  """``name=v1,v2`` items as {field: [values]}; a one-line ValueError names a bad item."""
  fields = {f.name: f for f in dataclasses.fields(Config)}
  grid = {}
  for item in items:
    if "=" not in item:
      raise ValueError(f"grid item {item!r} must look like name=v1,v2")
    name, values = item.split("=", 1)
    name = name.strip().replace("-", "_")
    if name not in fields:
      raise ValueError(f"unknown config field {name!r} in the grid")
    if name in grid:
      raise ValueError(f"{name} is in the grid twice: give its values in one item, name=v1,v2")
    parsed = []
    for text in values.split(","):
      try:
        value = _parse_value(fields[name], text.strip())
      except argparse.ArgumentTypeError as e:
        raise ValueError(f"grid item {item!r}: {e}") from None
      if value in parsed:   # the same point twice would pool its seeds into one row
        raise ValueError(f"grid item {item!r} lists {text.strip()!r} twice")
      parsed.append(value)
    grid[name] = parsed
  return grid


class _Parser(cli._Parser):   # the CLI's one-line argparse errors, as "sweep: error: ..."
  NAME = "sweep"


def ranking_table(results):
  """sweep.md's lines: grid points ranked by mean final eval return over their seeds, each with
  its difference from rank 1 (Student's t 95% interval of the per-seed differences: seed s of
  every point starts from the same key, so the two are paired by seed) and P(above rank 1), the
  chance that one of its seeds ends above one of rank 1's: a point whose interval holds 0 is not
  told apart from the best by these seeds."""
  from hyperjax.figures import difference_ci, probability_of_improvement
  ranked = {}
  for r in sorted(results, key=lambda r: r["seed"]):
    ranked.setdefault(json.dumps(r["point"]), []).append(r["final"])
  lines = ["| rank | grid point | seeds | final eval return (mean ± s.e.) | "
           "difference from rank 1 [95% CI] | P(above rank 1) |", "|---|---|---|---|---|---|"]
  order = sorted(ranked.items(), key=lambda kv: -np.mean(kv[1]))
  for rank, (point, finals) in enumerate(order, 1):
    se = np.std(finals, ddof=1) / np.sqrt(len(finals)) if len(finals) > 1 else 0.0
    if rank == 1:
      versus = "- | -"
    else:
      diff, low, high = difference_ci(finals, order[0][1], paired=True)
      ci = "n/a" if np.isnan(low) else f"{low:+.1f}, {high:+.1f}"
      versus = f"{diff:+.1f} [{ci}] | {probability_of_improvement(finals, order[0][1]):.2f}"
    lines.append(f"| {rank} | {point} | {len(finals)} | {np.mean(finals):.1f} ± {se:.1f} | "
                 f"{versus} |")
  return lines


def main(argv=None):
  p = _Parser(description=__doc__.splitlines()[0])
  p.add_argument("--preset", default=None)
  p.add_argument("--env", default=None)
  p.add_argument("--seeds", type=cli._parse_int, default=2)
  p.add_argument("--steps", type=cli._parse_int, default=None)
  p.add_argument("--out", default=None)
  p.add_argument("--force", action="store_true", help="write into an existing --out folder")
  p.add_argument("--grid", nargs="*", default=None, help="name=v1,v2 ... (default: "
                 + " ".join(DEFAULT_GRID) + ")")
  p.add_argument("--set", nargs="*", default=[], help="fixed overrides name=value")
  p.add_argument("--quiet", action="store_true")
  try:
    args = p.parse_args(argv)
  except SystemExit as e:   # --help (0) or a bad option (2, its line already written)
    return e.code
  try:
    check_seeds(args.seeds)
    grid = parse_grid(args.grid or DEFAULT_GRID)
    fixed = {k: v[0] for k, v in parse_grid(args.set).items()}
    if "actor_anchor" in grid or "actor_anchor" in fixed:
      raise ValueError("this sweeps pretraining, which has no LLP to anchor to: sweep "
                       "actor_anchor with `hyperjax transfer --actor-anchor 0,0.4,1`")
    preset = args.preset or ("fast" if jax.default_backend() != "cpu" else "cpu")
    static_names = [n for n in grid if n not in TRACED_FIELDS]
    traced_names = [n for n in grid if n in TRACED_FIELDS]
    base = dict(fixed, **({"env": args.env} if args.env else {}))
    combos_static = list(itertools.product(*[grid[n] for n in static_names]))
    combos_traced = list(itertools.product(*[grid[n] for n in traced_names]))
    cfgs = [make_config(preset, steps=args.steps, **base, **dict(zip(static_names, cs)))
            for cs in combos_static]
    out = runio.new_run_dir("sweep", args.out, args.force)
  except ValueError as e:
    print(f"sweep: error: {e}", file=sys.stderr)
    return 2
  results, all_rows = [], []
  for cs, cfg in zip(combos_static, cfgs):
    env = build_env(cfg)
    policy = make_actor_policy(env.observation_size, env.action_size, cfg.actor_hidden,
                               cfg.layer_norm)
    points = [dict(zip(static_names, cs), **dict(zip(traced_names, ct))) for ct in combos_traced]
    batch = [(i, cfg.seed + s) for i in range(len(points)) for s in range(args.seeds)]
    hps = stack_hparams([dataclasses.replace(cfg, **{k: points[i][k] for k in traced_names})
                         .validate().hparams() for i, _ in batch])
    keys = jax.numpy.stack([jax.random.PRNGKey(s) for _, s in batch])
    labels = [dict(method=json.dumps(points[i]), direction="any", seed=s) for i, s in batch]
    res = run_training(cfg, env, policy, keys, hps, {}, labels, quiet=args.quiet,
                       title=f"sweep {dict(zip(static_names, cs))}")
    all_rows += res.rows
    final = np.asarray(res.final["eval_return"])
    for b, (i, s) in enumerate(batch):
      curve = [r["eval_return"] for r in res.rows[b::len(batch)]]
      results.append(dict(point=points[i], seed=s, final=float(final[b]),
                          best=float(max(curve)), wall_s=res.wall_s))
  import csv
  with open(os.path.join(out, "curves.csv"), "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["point", "seed", "env_steps", "eval_return", "wall_s"])
    for r in all_rows:
      w.writerow([r["method"], r["seed"], r["env_steps"], f"{r['eval_return']:.2f}", r["wall_s"]])
  with open(os.path.join(out, "sweep.csv"), "w") as f:
    names = static_names + traced_names
    f.write(",".join(names + ["seed", "final_eval_return", "best_eval_return", "wall_s"]) + "\n")
    for r in results:
      f.write(",".join([str(r["point"][n]) for n in names]
                       + [str(r["seed"]), f"{r['final']:.2f}", f"{r['best']:.2f}", f"{r['wall_s']:.1f}"]) + "\n")
  lines = ranking_table(results)
  with open(os.path.join(out, "sweep.md"), "w") as f:
    f.write("\n".join(lines) + "\n")
  print("\n".join(lines))
  print(f"sweep: wrote {out}/sweep.csv and {out}/sweep.md")
  return 0


if __name__ == "__main__":
  sys.exit(main())
