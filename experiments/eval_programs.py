"""Does one policy score the same in a chunk's row and in a target check? The trainer's own
programs, one LLP, side by side.

A chunk row scores a policy snapshot with eval envs stepped in the same batched env step as the
training envs (``train.chunk``, its episodes staggered over ``eval_groups`` chunks); a target
check and the final evaluation score the params at a chunk's end with the eval envs alone
(``train.evaluate``). Both start from the same initial states with the same params and
observation statistics, so on a CPU they agree to the last digit on the point task; on an H100
the fifty-fifth GPU session's pairs near 6,000 all had the check higher (BENCHMARKS.md). This
script puts a pretraining run's LLP into the trainer's programs, compiled from the run's own
config, and scores it both ways::

  python experiments/eval_programs.py runs/pre --repeats 8 --precisions default,highest
  python experiments/eval_programs.py runs/pre --precisions highest --scopes policy,env

For each of ``--precisions`` (``jax.default_matmul_precision`` while the programs are traced: on
an H100 ``default`` lets XLA compute a float32 dot in TF32, ``highest`` keeps float32) and each
of ``--scopes`` (where that precision applies: ``all``, the whole programs; ``policy``, only the
policy's forward passes, acting and in the actor's loss; ``env``, only the env's step, MJX's
physics; the rest at the default precision) it compiles init, warmup, chunk and evaluate as
``hyperjax pretrain`` does, and for each repeat r (init key r: other initial states for the eval
and training envs) runs init -> warmup -> the learner's actor and observation statistics
replaced by the LLP's -> evaluate (the check) -> ``eval_groups`` chunks, whose last row scores
the snapshot the first chunk took, the LLP (the row). The training envs act and learn as in a
run, so the row's env step is the run's. Prints a row per repeat (the check's mean return, the
row's, the check minus the row, the seconds of the check and of a chunk) and per setting
(``highest``, ``highest@policy``, ``highest@env``; ``default`` once, whatever the scopes; each
with ``+eval_step=apart`` or ``+eval_precision=highest`` where those are overridden) the
differences' mean and 95% t interval, how many above and below, the row's and the check's mean,
and the median seconds of a check and of a chunk (the programs' cost at that setting). As each
program is lowered it counts its dots by precision (logged: where a setting's float32 reached).
``--json`` writes the rows, the summaries and the counts. ``--eval-envs``, ``--eval-every``,
``--eval-step`` and ``--eval-precision`` override the run's ``num_eval_envs``, ``eval_every``,
``eval_step`` and ``eval_precision`` (more episodes per repeat; the eval envs stepped apart
from the training envs, at their batch size in a check; the trainer's float32 evaluation:
other programs than the run's).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import os
import re
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import jax.numpy as jnp
import numpy as np

PRECISIONS = ("default", "high", "highest", "bfloat16", "tensorfloat32", "float32")
SCOPES = ("all", "policy", "env")


def parse_names(text: str, option: str, noun: str, allowed) -> list[str]:
  """``--option a,b`` as a list of names from ``allowed``; one-line ValueErrors otherwise."""
  names = [p.strip() for p in text.split(",") if p.strip()]
  if not names:
    raise ValueError(f"{option} is empty: name one or more of " + ", ".join(allowed))
  bad = [p for p in names if p not in allowed]
  if bad:
    raise ValueError(f"unknown {noun} {bad[0]!r}: expected one of {', '.join(allowed)}")
  return names


def settings(precisions, scopes) -> list[tuple[str, str, str]]:
  """(label, precision, scope) for each precision and scope; ``default`` once (its scopes are
  the same programs)."""
  out = []
  for precision in precisions:
    for scope in (["all"] if precision == "default" else scopes):
      label = precision if scope == "all" else f"{precision}@{scope}"
      if label not in [o[0] for o in out]:
        out.append((label, precision, scope))
  return out


class StepUnder:
  """``env`` whose ``step`` is traced at ``precision`` (``train.at_precision``); everything else
  its own."""

  def __init__(self, env, precision: str):
    from hyperjax.train import at_precision
    self._env, self.step = env, at_precision(precision, env.step)

  def __getattr__(self, name):
    return getattr(self._env, name)


def scoped(env, policy, precision: str, scope: str):
  """The env and policy whose parts in ``scope`` trace at ``precision`` (``all``: neither
  wrapped, the caller traces everything under it)."""
  if scope == "policy":
    from hyperjax.train import at_precision
    return env, policy._replace(apply=at_precision(precision, policy.apply))
  if scope == "env":
    return StepUnder(env, precision), policy
  return env, policy


_DOT = re.compile(r"stablehlo\.dot_general\b[^\n]*")
_PRECISION = re.compile(r"precision = \[(\w+), (\w+)\]")


def dot_precisions(text: str) -> dict:
  """{precision: count} over the ``dot_general`` ops of a lowered program's StableHLO text (the
  left operand's precision; ``unset`` where a dot names none)."""
  counts = collections.Counter()
  for line in _DOT.findall(text):
    m = _PRECISION.search(line)
    counts[m.group(1) if m else "unset"] += 1
  return dict(sorted(counts.items()))


def _fmt_dots(dots: dict) -> str:
  return "; ".join(f"{name} " + ", ".join(f"{k} {v}" for k, v in counts.items())
                   for name, counts in dots.items())


def with_llp(state, actor, obs_stats):
  """``state`` (a batch of one TrainState) with its learner acting as the LLP: the actor params
  and (unless None) the observation statistics replaced; critics, targets and optimiser states
  untouched."""
  one = lambda tree: jax.tree.map(lambda x: jnp.asarray(x)[None], tree)
  learner = state.learner.replace(policy=one(actor))
  if obs_stats is not None:
    learner = learner.replace(obs_stats=one(obs_stats))
  return state.replace(learner=learner)


def score(run_dir: str, seed_index: int = 0, repeats: int = 4, precisions=("default",),
          eval_envs: int | None = None, eval_every: int | None = None, log=print,
          scopes=("all",), dots: dict | None = None, eval_step: str | None = None,
          eval_precision: str | None = None) -> dict:
  """{setting: [dict(repeat, check, row, check_stderr, row_stderr)]}, a setting per precision
  and scope (``settings``); see the module's doc. ``dots``, a dict, gets {setting: {program:
  dot_precisions}}, read from each program as it is lowered. One-line ValueErrors for a bad run,
  seed index or override."""
  from hyperjax.render import load_run_policy
  from hyperjax.runner import Compiler, stack_hparams

  if repeats <= 0:
    raise ValueError(f"--repeats must be positive, got {repeats}")
  rp = load_run_policy(run_dir, seed_index=seed_index)
  if rp.method != "pretrain":
    raise ValueError(f"{run_dir} is a transfer run: the LLP comes from a pretraining run")
  overrides = {k: v for k, v in dict(num_eval_envs=eval_envs, eval_every=eval_every,
                                     eval_step=eval_step, eval_precision=eval_precision).items()
               if v is not None}
  # the check from the rows' own eval states (a run's final_eval_envs would play others)
  cfg = dataclasses.replace(rp.cfg, **overrides, final_eval_envs=0).validate()
  hps = stack_hparams([cfg.hparams()])
  groups = cfg.eval_groups
  stats = rp.obs_stats if cfg.obs_norm else None
  out = {}
  # The trainer's own evaluation options, where overridden, name every setting too.
  suffix = "".join(f"+{k}={v}" for k, v in (("eval_step", eval_step),
                                            ("eval_precision", eval_precision)) if v is not None)
  for label, precision, scope in settings(precisions, scopes):
    label += suffix
    env, policy = scoped(rp.env, rp.policy, precision, scope)
    with jax.default_matmul_precision(precision if scope == "all" else "default"):
      t0 = time.perf_counter()
      counted = {}   # the chunk's and the evaluation's dots by precision, as they are lowered

      def count(name, lowered):
        if name in ("chunk", "evaluate"):
          counted[name] = dot_precisions(lowered.as_text())

      compiler = Compiler(on_lowered=count)
      programs = compiler.add(cfg, env, policy, jnp.stack([jax.random.PRNGKey(0)]), hps, {})
      compiler.finish()
      c = programs.compiled
      counted = {n: counted[n] for n in ("chunk", "evaluate")}   # in that order
      if dots is not None:
        dots[label] = counted
      log(f"[eval_programs] {label}: programs compiled in {time.perf_counter() - t0:.1f}s "
          f"({cfg.num_envs} training envs, {groups} group(s) of {cfg.num_eval_envs} eval envs); "
          f"dots: {_fmt_dots(counted)}")
      rows = []
      for r in range(repeats):
        keys = jnp.stack([jax.random.PRNGKey(r)])
        state = with_llp(c["warmup"](c["init"](keys, hps, {}), hps, {}), rp.params, stats)
        jax.block_until_ready(state)
        t_check = time.perf_counter()
        check = jax.device_get(c["evaluate"](state, hps, {}))
        t_chunks = time.perf_counter()
        for _ in range(groups):   # the first chunk's snapshot is the LLP; the last one's row
          state, metrics = c["chunk"](state, hps, {})
        metrics = jax.device_get(metrics)
        t_end = time.perf_counter()
        if not bool(np.asarray(metrics["eval_valid"])[0]):
          raise RuntimeError("the last chunk's row is not valid: eval_groups miscounted")
        row = dict(repeat=r, check=float(check["eval_return"][0]),
                   row=float(metrics["eval_return"][0]),
                   check_stderr=float(check["eval_return_stderr"][0]),
                   row_stderr=float(metrics["eval_return_stderr"][0]),
                   check_s=t_chunks - t_check, chunk_s=(t_end - t_chunks) / groups)
        rows.append(row)
        log(f"[eval_programs] {label} repeat {r}: check {row['check']:.1f}, row "
            f"{row['row']:.1f}, check - row {row['check'] - row['row']:+.1f} (check "
            f"{row['check_s']:.2f}s, chunks {row['chunk_s']:.2f}s each)")
      out[label] = rows
  return out


def summary(rows: list[dict]) -> dict:
  """The check minus the row over repeats: mean, its 95% t interval, signs; both means; the
  median seconds of a check and of a chunk (None where the rows hold no times)."""
  from hyperjax.figures import t_mean_ci
  d = np.array([r["check"] - r["row"] for r in rows])
  mean, lo, hi = t_mean_ci(d)
  finite = lambda x: float(x) if np.isfinite(x) else None   # one repeat: no interval (JSON null)
  times = lambda k: [r[k] for r in rows if k in r]
  median = lambda k: float(np.median(times(k))) if times(k) else None
  return dict(repeats=len(rows), mean_diff=float(mean), ci_low=finite(lo), ci_high=finite(hi),
              above=int(np.sum(d > 0)), below=int(np.sum(d < 0)), equal=int(np.sum(d == 0)),
              check_mean=float(np.mean([r["check"] for r in rows])),
              row_mean=float(np.mean([r["row"] for r in rows])),
              check_s=median("check_s"), chunk_s=median("chunk_s"))


def _signed(x) -> str:
  return "-" if x is None else f"{x:+.1f}"


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("run_dir", help="a pretraining run directory (its config.json and llp/)")
  p.add_argument("--seed-index", type=int, default=0, help="which of the run's seeds' LLP")
  p.add_argument("--repeats", type=int, default=4, help="init keys 0..R-1, one pair each")
  p.add_argument("--precisions", default="default",
                 help="comma-separated jax_default_matmul_precision values, each compiled apart")
  p.add_argument("--scopes", default="all",
                 help="where a precision other than default applies: all, policy, env "
                      "(comma-separated, each compiled apart)")
  p.add_argument("--eval-envs", type=int, default=None, help="override num_eval_envs")
  p.add_argument("--eval-every", type=int, default=None, help="override eval_every")
  p.add_argument("--eval-step", default=None, help="override eval_step (shared or apart)")
  p.add_argument("--eval-precision", default=None,
                 help="override eval_precision (default or highest: the trainer's own float32 "
                      "evaluation, rows and checks)")
  p.add_argument("--json", default=None, help="also write the rows and summaries here")
  args = p.parse_args(argv)
  try:
    precisions = parse_names(args.precisions, "--precisions", "precision", PRECISIONS)
    scopes = parse_names(args.scopes, "--scopes", "scope", SCOPES)
    dots = {}
    result = score(args.run_dir, args.seed_index, args.repeats, precisions, args.eval_envs,
                   args.eval_every, scopes=scopes, dots=dots, eval_step=args.eval_step,
                   eval_precision=args.eval_precision)
  except ValueError as e:
    raise SystemExit(f"eval_programs.py: {e}") from None
  print("| setting | repeats | check (mean) | row (mean) | check - row [95% t] | above / below "
        "| check s | chunk s |")
  print("|---|---:|---:|---:|---:|---:|---:|---:|")
  summaries = {}
  for label, rows in result.items():
    s = summaries[label] = summary(rows)
    print(f"| {label} | {s['repeats']} | {s['check_mean']:.1f} | {s['row_mean']:.1f} | "
          f"{s['mean_diff']:+.1f} [{_signed(s['ci_low'])}, {_signed(s['ci_high'])}] | "
          f"{s['above']} / {s['below']} | {s['check_s']:.2f} | {s['chunk_s']:.2f} |")
  if args.json:
    with open(args.json, "w") as f:
      json.dump(dict(rows=result, summaries=summaries, dots=dots), f, indent=1)
  return 0


if __name__ == "__main__":
  sys.exit(main())
