"""Paper figures and the results table from run directories (``config.json`` + ``metrics.csv``).

- Figure 2 (``figure_pretrain``): LLP pretraining on the source task, eval return vs env steps.
- Figure 3 (``figure_transfer``): one panel per task direction, one line per transfer method.
- ``results_table``: final return, AUC, jumpstart and steps-to-threshold per method x direction,
  each a mean over seeds with a 95% Student-t confidence interval; then each method's difference
  from fine-tuning per direction (``differences``: a Student-t CI of the difference of the means,
  paired by seed, and the probability of improvement), also written as ``differences.csv``.

Curves are mean +- standard error over seeds; the table's intervals are Student-t CIs of the mean
over seeds (``t_mean_ci``; until 2026-12-24 percentile-bootstrap ones, ``bootstrap_mean_ci``, which
are too narrow for a few seeds: ``experiments/ci_coverage.py``). ``make_figures`` (CLI: ``python
-m hyperjax.figures``) discovers runs under ``runs/`` and writes everything into ``runs/figures``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import re
import sys
from dataclasses import dataclass, field

import numpy as np

from hyperjax.runio import is_archive, make_dirs, read_config, read_metrics, unpack_archive

THRESHOLD = 6000.0            # the Ant source task counts as solved at this eval return
NAMED_DIRECTIONS = ("+x", "-x", "+y", "-y")
METHOD_ORDER = ("hlp", "finetune", "scratch", "zeroshot")
# Okabe-Ito colours (colour-blind safe); the known methods keep theirs in every figure.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#E69F00", "#CC79A7", "#56B4E9", "#000000",
           "#882255", "#44AA99")
METHOD_COLORS = {"hlp": PALETTE[0], "finetune": PALETTE[1], "scratch": PALETTE[2],
                 "zeroshot": "#555555"}
STYLE = {
    "figure.dpi": 150,
    "savefig.dpi": 150,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.05,
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.6,
}
SHADE_ALPHA = 0.2
STEPS_LABEL = "environment steps"
CI_LEVEL = 0.95
RUN_SEP = ": "                # 'RUN: method', a method's curves of a run kept apart from another's
BOOTSTRAP_RESAMPLES = 9999


@dataclass
class Curve:
  """One seed's eval curve: finite eval returns sorted by env step."""
  run: str
  method: str
  direction: str
  seed: int
  steps: np.ndarray
  returns: np.ndarray


@dataclass
class Run:
  """A run directory's kind, label, episode length and per-seed curves."""
  path: str
  kind: str
  label: str
  episode_length: int | None
  curves: list[Curve] = field(default_factory=list)


# Loading ---------------------------------------------------------------------------------------

def is_run_dir(path: str) -> bool:
  return (os.path.isfile(os.path.join(path, "config.json"))
          and os.path.isfile(os.path.join(path, "metrics.csv")))


def discover_runs(root: str = "runs") -> list[str]:
  """All run directories (config.json + metrics.csv) at or below ``root``, sorted."""
  found = []
  for path, dirs, _ in os.walk(root):
    dirs.sort()
    if is_run_dir(path):
      found.append(path)
      dirs.clear()   # a run's own subfolders (tb/, checkpoints/) hold no further runs
  return sorted(found)


def _expand(runs: list[str]) -> list[str]:
  """Run directories given directly, or found below a folder that is not itself a run or in an
  archive of runs (``.tgz``, ``.tar.gz``, ``.tar``: the GPU sessions' committed raw files)."""
  out = []
  for path in runs:
    if is_archive(path):
      found = discover_runs(unpack_archive(path, "--runs"))
      if not found:
        raise ValueError(f"--runs {path} holds no run directory (config.json + metrics.csv)")
      out.extend(found)
    elif is_run_dir(path):
      out.append(path)
    elif os.path.isdir(path):
      out.extend(discover_runs(path))
    else:
      raise ValueError(f"{path} is neither a run directory (config.json + metrics.csv) nor a "
                       f"folder of runs")
  return list(dict.fromkeys(out))


def load_run(path: str) -> Run:
  """Reads one run directory into per-(method, direction, seed) curves.

  Rows with a non-finite ``eval_return`` are dropped; a seed's rows are sorted by env step (a
  repeated step keeps its last row, as a resumed run rewrites it).
  """
  meta = read_config(path)
  cfg = meta.get("config", {}) or {}
  rows = read_metrics(os.path.join(path, "metrics.csv"))
  by_key: dict[tuple, dict[int, float]] = {}
  for row in rows:
    value = row.get("eval_return")
    if not isinstance(value, float) or not math.isfinite(value):
      continue
    if not isinstance(row.get("env_steps"), int):
      continue
    key = (str(row["method"]), str(row["direction"]), int(row["seed"]))
    by_key.setdefault(key, {})[row["env_steps"]] = value
  name = os.path.basename(os.path.normpath(path))
  curves = []
  for (method, direction, seed), points in sorted(by_key.items()):
    steps = np.array(sorted(points), dtype=np.float64)
    returns = np.array([points[int(s)] for s in steps], dtype=np.float64)
    curves.append(Curve(name, method, direction, seed, steps, returns))
  kind = meta.get("kind")
  if kind is None:
    kind = "pretrain" if curves and all(c.method == "pretrain" for c in curves) else "transfer"
  label = str(meta.get("label") or meta.get("name") or name)
  episode_length = cfg.get("episode_length")
  return Run(path, str(kind), label, int(episode_length) if episode_length else None, curves)


def _load(runs: list[str]) -> list[Run]:
  loaded = []
  for path in runs:
    run = load_run(path)
    if not run.curves:
      print(f"figures: skipping {path}: no eval rows in metrics.csv yet")
      continue
    loaded.append(run)
  return loaded


# Curve and seed statistics ---------------------------------------------------------------------

def mean_curve(curves: list[Curve]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
  """Mean and standard error over seeds on the union of their eval steps.

  A seed is linearly interpolated between its own eval points and left out outside them, so seeds
  that evaluated at different steps (or stopped early) still average sensibly.

  Returns:
    (steps, mean, stderr, n): stderr = std(ddof=1) / sqrt(n), 0 where n < 2.
  """
  steps = np.unique(np.concatenate([c.steps for c in curves]))
  values = np.full((len(curves), len(steps)), np.nan)
  for i, c in enumerate(curves):
    inside = (steps >= c.steps[0]) & (steps <= c.steps[-1])
    values[i, inside] = np.interp(steps[inside], c.steps, c.returns)
  n = np.sum(np.isfinite(values), axis=0)
  mean = np.nanmean(values, axis=0)
  stderr = np.zeros_like(mean)
  many = n >= 2
  if np.any(many):
    stderr[many] = np.nanstd(values[:, many], axis=0, ddof=1) / np.sqrt(n[many])
  return steps, mean, stderr, n


def final_return(c: Curve) -> float:
  """Eval return at the seed's last eval point."""
  return float(c.returns[-1])


def jumpstart(c: Curve) -> float:
  """Eval return at the seed's first eval point (before or at the start of training)."""
  return float(c.returns[0])


def auc(c: Curve) -> float:
  """Area under the eval curve (trapezoid over env steps) / the step span: the mean return over
  training. A single eval point gives its return."""
  span = c.steps[-1] - c.steps[0]
  if span <= 0:
    return float(np.mean(c.returns))
  area = np.sum(0.5 * (c.returns[1:] + c.returns[:-1]) * np.diff(c.steps))
  return float(area / span)


def steps_to_threshold(c: Curve, threshold: float = THRESHOLD) -> float | None:
  """Env steps of the seed's first eval point with return >= threshold; None if never."""
  hit = np.nonzero(c.returns >= threshold)[0]
  return float(c.steps[hit[0]]) if len(hit) else None


def _no_interval(values):
  """(values as an array, the result where no interval can be drawn or None): none gives nan
  for all three, one value (mean, nan, nan), values that are all equal (v, v, v)."""
  x = np.asarray(values, dtype=np.float64)
  if len(x) == 0:
    return x, (math.nan, math.nan, math.nan)
  mean = float(np.mean(x))
  if len(x) < 2:
    return x, (mean, math.nan, math.nan)
  return x, ((mean, mean, mean) if np.ptp(x) == 0 else None)


def bootstrap_mean_ci(values, level: float = CI_LEVEL, seed: int = 0) -> tuple[float, float, float]:
  """Mean over seeds and its percentile-bootstrap confidence interval (scipy.stats.bootstrap).

  Fewer than two values give (mean, nan, nan); values that are all equal give (v, v, v).
  """
  from scipy import stats
  x, done = _no_interval(values)
  if done:
    return done
  mean = float(np.mean(x))
  res = stats.bootstrap((x,), np.mean, confidence_level=level, n_resamples=BOOTSTRAP_RESAMPLES,
                        method="percentile", vectorized=True, rng=np.random.default_rng(seed))
  low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
  # The percentile interval of a mean always brackets it; guard against round-off anyway.
  return mean, min(low, mean), max(high, mean)


def t_mean_ci(values, level: float = CI_LEVEL) -> tuple[float, float, float]:
  """Mean over seeds and its Student-t confidence interval (mean +- t * s.e., n - 1 degrees of
  freedom): what the results table reports. Fewer than two values give (mean, nan, nan); values
  that are all equal give (v, v, v); none, nan for all three."""
  from scipy import stats
  x, done = _no_interval(values)
  if done:
    return done
  mean = float(np.mean(x))
  se = float(np.std(x, ddof=1) / np.sqrt(len(x)))
  half = float(stats.t.ppf(0.5 + level / 2, len(x) - 1)) * se
  return mean, mean - half, mean + half


def difference_ci(a, b, paired: bool = False,
                  level: float = CI_LEVEL) -> tuple[float, float, float]:
  """mean(a) - mean(b) and its Student-t confidence interval: ``paired`` (a[i] and b[i] are one
  seed's two runs), the one-sample interval of the per-seed differences; else Welch's interval
  (unequal variances, Welch-Satterthwaite degrees of freedom).

  Not a bootstrap: with the few seeds RL runs have, a percentile bootstrap's interval is too
  narrow (for normal data of 5 values its nominal 95% covers ~84%, of 10 ~90%:
  ``experiments/ci_coverage.py``), while t's holds its level for normal data. Either sample with
  fewer than two values gives (difference, nan, nan); a zero standard error (d, d, d); an empty
  sample nan for all three.
  """
  from scipy import stats
  x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
  if len(x) == 0 or len(y) == 0:
    return math.nan, math.nan, math.nan
  if paired:
    if len(x) != len(y):
      raise ValueError(f"difference_ci: paired samples of {len(x)} and {len(y)} values")
    return t_mean_ci(x - y, level)
  diff = float(np.mean(x) - np.mean(y))
  if len(x) < 2 or len(y) < 2:
    return diff, math.nan, math.nan
  vx, vy = np.var(x, ddof=1) / len(x), np.var(y, ddof=1) / len(y)
  se = float(np.sqrt(vx + vy))
  if se == 0:
    return diff, diff, diff
  dof = (vx + vy) ** 2 / (vx ** 2 / (len(x) - 1) + vy ** 2 / (len(y) - 1))
  half = float(stats.t.ppf(0.5 + level / 2, dof)) * se
  return diff, diff - half, diff + half


def probability_of_improvement(a, b) -> float:
  """P(X > Y) for X a value of ``a`` and Y one of ``b``, each pair counted once and ties half
  (the Mann-Whitney U statistic over len(a) * len(b); Agarwal et al., 2021, "probability of
  improvement"). nan when either is empty."""
  x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
  if len(x) == 0 or len(y) == 0:
    return math.nan
  above = (x[:, None] > y[None, :]).sum() + 0.5 * (x[:, None] == y[None, :]).sum()
  return float(above / (len(x) * len(y)))


# Ordering and formatting -----------------------------------------------------------------------

def _direction_key(direction: str):
  if direction in NAMED_DIRECTIONS:
    return (0, NAMED_DIRECTIONS.index(direction), "")
  try:
    return (1, float(direction), "")
  except ValueError:
    return (2, 0.0, direction)


def _split_label(method: str) -> tuple[str, str]:
  """``'RUN: hlp-anchor0.4'`` (a curve of a run kept apart, see ``_transfer_curves``) ->
  ``('RUN', 'hlp-anchor0.4')``; a plain method -> ``('', method)``."""
  run, sep, name = method.rpartition(RUN_SEP)
  return (run, name) if sep else ("", method)


def _method_key(method: str):
  run, method = _split_label(method)
  base = method.split("-")[0]
  rank = METHOD_ORDER.index(base) if base in METHOD_ORDER else len(METHOD_ORDER)
  return (rank, method != base, method, run)   # one method's runs side by side


def _is_zeroshot(method: str) -> bool:
  method = _split_label(method)[1]
  return method == "zeroshot" or method.startswith("zeroshot-")


def _colors(names: list[str], fixed: dict[str, str] | None = None) -> dict[str, str]:
  """``fixed`` colours where given, then the unused palette colours in order (cycling)."""
  fixed = METHOD_COLORS if fixed is None else fixed
  colors = {n: fixed[n] for n in names if n in fixed}
  free = [c for c in PALETTE if c not in colors.values()] or list(PALETTE)
  for i, name in enumerate(n for n in names if n not in colors):
    colors[name] = free[i % len(free)]
  return colors


def _fmt_steps(x: float, _pos=None) -> str:
  if abs(x) >= 1e6:
    return f"{x / 1e6:g}M"
  if abs(x) >= 1e3:
    return f"{x / 1e3:g}k"
  return f"{x:g}"


def _n_label(counts: list[int]) -> str:
  """Seeds per direction, for a legend: "n=1 seed", "n=5 seeds", "n=3\u20135 seeds"."""
  low, high = min(counts), max(counts)
  return (f"n={low} seed{'' if low == 1 else 's'}" if low == high
          else f"n={low}\u2013{high} seeds")


def _return_label(runs: list[Run]) -> str:
  lengths = {r.episode_length for r in runs if r.episode_length}
  length = lengths.pop() if len(lengths) == 1 else 1000
  return f"evaluation return ({length}-step episode)"


def _short_names(paths: list[str]) -> list[str]:
  """The fewest trailing path parts that tell ``paths`` apart: ``a/runs/tr``, ``b/runs/tr`` ->
  ``a/runs/tr``, ``b/runs/tr``; ``runs/tr-1``, ``runs/tr-2`` -> ``tr-1``, ``tr-2``."""
  parts = [os.path.normpath(os.path.abspath(p)).split(os.sep) for p in paths]
  for k in range(1, max((len(q) for q in parts), default=0) + 1):
    names = ["/".join(q[-k:]) for q in parts]
    if len(set(names)) == len(names):
      return names
  return [os.path.normpath(p) for p in paths]   # the same directory twice: _expand dedupes


def _transfer_curves(loaded: list[Run]) -> list[Curve]:
  """The transfer runs' curves, seeds pooled over runs: seeds 0-4 in one run and 5-9 in another
  make one line of 10 seeds. A method whose (direction, seed) two runs both hold, though, was run
  twice as two experiments (e.g. with and without an option): its curves are kept apart by run,
  each labelled ``'RUN: method'`` with RUN the shortest path suffix that tells the runs apart.
  Other methods (a zero-shot run that only one of them holds) keep their names."""
  runs = [r for r in loaded if r.kind != "pretrain"]
  owner: dict[tuple, int] = {}
  apart: set[str] = set()
  for i, run in enumerate(runs):
    for c in run.curves:
      if owner.setdefault((c.method, c.direction, c.seed), i) != i:
        apart.add(c.method)
  holders = sorted({i for i, run in enumerate(runs) for c in run.curves if c.method in apart})
  names = dict(zip(holders, _short_names([runs[i].path for i in holders])))
  return [dataclasses.replace(c, method=f"{names[i]}{RUN_SEP}{c.method}")
          if c.method in apart else c for i, run in enumerate(runs) for c in run.curves]


def _pyplot():
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt
  return plt


def _plot_band(ax, curves: list[Curve], color: str, label: str) -> None:
  steps, mean, stderr, _ = mean_curve(curves)
  if len(steps) == 1:
    ax.errorbar(steps, mean, yerr=stderr, fmt="o", color=color, label=label, capsize=2)
    return
  ax.plot(steps, mean, color=color, label=label)
  ax.fill_between(steps, mean - stderr, mean + stderr, color=color, alpha=SHADE_ALPHA,
                  linewidth=0)


def _format_axes(ax) -> None:
  from matplotlib.ticker import FuncFormatter
  ax.xaxis.set_major_formatter(FuncFormatter(_fmt_steps))
  ax.set_xlim(left=0)


# Figures ---------------------------------------------------------------------------------------

def figure_pretrain(runs: list[str], out_png: str, threshold: float = THRESHOLD) -> str:
  """Figure 2: LLP pretraining eval return vs env steps, mean +- s.e. over seeds, one line per run
  directory, with the solve threshold as a dashed line. Returns ``out_png``."""
  loaded = _load(_expand(runs))
  if not loaded:
    raise ValueError("figure_pretrain: none of the given runs has eval rows")
  plt = _pyplot()
  lines = []
  for run in loaded:
    for method in sorted({c.method for c in run.curves}, key=_method_key):
      curves = [c for c in run.curves if c.method == method]
      name = run.label if method == "pretrain" else f"{run.label} ({method})"
      lines.append((name, curves))
  colors = _colors([name for name, _ in lines], fixed={})
  with plt.rc_context(STYLE):
    fig, ax = plt.subplots(figsize=(5.0, 3.3))
    for name, curves in lines:
      n = len({(c.run, c.seed) for c in curves})
      _plot_band(ax, curves, colors[name], f"{name} (n={n} seed{'' if n == 1 else 's'})")
    ax.axhline(threshold, color="0.3", linestyle="--", linewidth=1.0,
               label=f"solve threshold ({threshold:g})")
    ax.set_xlabel(STEPS_LABEL)
    ax.set_ylabel(_return_label(loaded))
    ax.set_title("LLP pretraining on the source task (mean \u00b1 s.e. over seeds)")
    _format_axes(ax)
    ax.legend(loc="best")
    fig.tight_layout()
    _makedirs_for(out_png)
    fig.savefig(out_png)
    plt.close(fig)
  return out_png


def figure_transfer(runs: list[str], out_png: str) -> str:
  """Figure 3: one panel per direction (+x, -x, +y, -y, then any others), one line per method
  (mean +- s.e. over seeds; zeroshot as a dashed horizontal line). Returns ``out_png``."""
  loaded = _load(_expand(runs))
  curves = _transfer_curves(loaded)
  if not curves:
    raise ValueError("figure_transfer: none of the given runs has eval rows")
  directions = sorted({c.direction for c in curves}, key=_direction_key)
  methods = sorted({c.method for c in curves}, key=_method_key)
  colors = _colors(methods)
  counts = {m: [len({(c.run, c.seed) for c in curves if c.method == m and c.direction == d})
                for d in directions] for m in methods}
  labels = {m: f"{m} ({_n_label([k for k in counts[m] if k])})" for m in methods}
  plt = _pyplot()
  ncols = 2 if len(directions) <= 4 else 3
  ncols = min(ncols, len(directions))
  nrows = math.ceil(len(directions) / ncols)
  with plt.rc_context(STYLE):
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 2.6 * nrows + 0.5),
                             sharex=True, sharey=True, squeeze=False)
    for ax, direction in zip(axes.flat, directions):
      for method in methods:
        cell = [c for c in curves if c.method == method and c.direction == direction]
        if not cell:
          continue
        if _is_zeroshot(method):
          per_seed = np.array([np.mean(c.returns) for c in cell])
          mean = float(np.mean(per_seed))
          se = float(np.std(per_seed, ddof=1) / np.sqrt(len(per_seed))) if len(cell) > 1 else 0.0
          ax.axhline(mean, color=colors[method], linestyle="--", linewidth=1.2,
                     label=labels[method])
          if se > 0:
            ax.axhspan(mean - se, mean + se, color=colors[method], alpha=SHADE_ALPHA / 2,
                       linewidth=0)
        else:
          _plot_band(ax, cell, colors[method], labels[method])
      ax.set_title(_direction_title(direction))
    for i, ax in enumerate(axes.flat):
      # Only once every panel holds its lines: set_xlim turns the shared x-axis's autoscaling
      # off, so a first panel with only a zero-shot line (axhline: no x data) would fix it at 0-1.
      _format_axes(ax)
      if i >= len(directions):
        ax.set_visible(False)
      elif i + ncols >= len(directions):   # nothing below it: it shows the step ticks
        ax.tick_params(labelbottom=True)
    handles = {}
    for ax in axes.flat:
      for h, name in zip(*ax.get_legend_handles_labels()):
        handles.setdefault(name, h)
    names = [labels[m] for m in methods if labels[m] in handles]
    fig.supxlabel(STEPS_LABEL, fontsize=STYLE["axes.labelsize"])
    fig.supylabel(_return_label(loaded), fontsize=STYLE["axes.labelsize"])
    fig.suptitle("Transfer to new task directions (mean \u00b1 s.e. over seeds)",
                 fontsize=STYLE["axes.titlesize"] + 1)
    fig.tight_layout()
    # Below the x label; savefig's tight bbox grows the canvas to hold it.
    max_ncol = 3 if ncols == 2 else 5   # no wider than the panels
    ncol = len(names) if len(names) <= max_ncol else math.ceil(len(names) / 2)
    fig.legend([handles[n] for n in names], names, loc="upper center", ncol=ncol,
               bbox_to_anchor=(0.5, 0.0))
    _makedirs_for(out_png)
    fig.savefig(out_png)
    plt.close(fig)
  return out_png


def _direction_title(direction: str) -> str:
  if direction in NAMED_DIRECTIONS:
    return f"direction {direction}"
  try:
    return f"direction {float(direction):g}\u00b0"
  except ValueError:
    return f"direction {direction}"


def _makedirs_for(path: str) -> None:
  folder = os.path.dirname(path)
  if folder:
    make_dirs(folder, "output folder")


# Results table ---------------------------------------------------------------------------------

QUANTITIES = (("final_return", final_return), ("auc", auc), ("jumpstart", jumpstart))
CSV_COLUMNS = (("section", "runs", "direction", "method", "seeds")
               + tuple(f"{q}_{s}" for q, _ in QUANTITIES for s in ("mean", "ci_low", "ci_high"))
               + ("threshold", "threshold_reached", "steps_to_threshold_median"))
BASELINE = "finetune"         # the paper's baseline: the other methods' differences are from it
DIFFERENCES = (("final_return", final_return), ("auc", auc))
DIFF_COLUMNS = (("direction", "method", "baseline", "seeds", "baseline_seeds", "paired")
                + tuple(f"{q}_{s}" for q, _ in DIFFERENCES
                        for s in ("diff", "diff_ci_low", "diff_ci_high", "p_above")))
_ANCHOR_SUFFIX = re.compile(r"-anchor[0-9.e+-]+$")
BASELINE_HELP = ("the method the others are compared with in the table's differences, at the same "
                 "actor-anchor weight (default: finetune, where the runs have it), e.g. hlp to "
                 "compare modulation variants with the paper's HLP")


def baseline_of(method: str, present, baseline: str = BASELINE) -> str | None:
  """The label ``method`` is compared with: ``baseline`` (fine-tuning unless said) at the same
  actor-anchor weight (``hlp-anchor0.4`` -> ``finetune-anchor0.4``; ``hlp``, ``hlp-lora`` ->
  ``finetune``) and, for a curve kept apart by run, the same run's first. None for the baseline
  itself, zero-shot, or when ``present`` (the labels of one direction) holds no such label."""
  run, name = _split_label(method)
  anchor = _ANCHOR_SUFFIX.search(name)
  target = baseline + (anchor.group(0) if anchor else "")
  if name == target or _is_zeroshot(method):
    return None
  for candidate in ([f"{run}{RUN_SEP}{target}"] if run else []) + [target]:
    if candidate in present:
      return candidate
  return None


def check_baseline(curves: list[Curve], baseline: str) -> None:
  """A one-line ValueError when no transfer curve is ``baseline``'s (at any anchor weight)."""
  names = sorted({_ANCHOR_SUFFIX.sub("", _split_label(c.method)[1]) for c in curves},
                 key=_method_key)
  if baseline not in names:
    raise ValueError(f"--baseline {baseline!r} names no transfer method of the runs"
                     + (f" ({', '.join(names)})" if names else " (they hold no transfer run)"))


def differences(curves: list[Curve], baseline: str = BASELINE) -> list[dict]:
  """One row per direction and method that has a baseline (``baseline_of``): the difference of
  the mean final return and of the mean AUC over seeds with a 95% Student-t CI, and the
  probability that a seed of the method ends above a seed of the baseline.

  Where both hold the same seeds (two or more) the difference is paired by seed: seed s of a
  transfer method starts from LLP seed s mod the LLP's seeds whatever the method, so its two
  runs share the LLP, which moves both (the forty-fifth GPU session's final returns correlate
  0.45-0.85 between the HLP and fine-tuning over seeds). The CI (``difference_ci``) is then
  Student's t interval of the per-seed differences; otherwise Welch's."""
  rows = []
  for direction in sorted({c.direction for c in curves}, key=_direction_key):
    cells: dict[str, list[Curve]] = {}
    for c in curves:
      if c.direction == direction:
        cells.setdefault(c.method, []).append(c)
    for method in sorted(cells, key=_method_key):
      other = baseline_of(method, cells, baseline)
      if other is None:
        continue
      mine = sorted(cells[method], key=lambda c: c.seed)
      theirs = sorted(cells[other], key=lambda c: c.seed)
      paired = len(mine) >= 2 and [c.seed for c in mine] == [c.seed for c in theirs]
      row = dict(direction=direction, method=method, baseline=other,
                 seeds=len(mine), baseline_seeds=len(theirs), paired=paired)
      for name, fn in DIFFERENCES:
        a, b = [fn(c) for c in mine], [fn(c) for c in theirs]
        diff, low, high = difference_ci(a, b, paired=paired)
        row.update({f"{name}_diff": diff, f"{name}_diff_ci_low": low,
                    f"{name}_diff_ci_high": high,
                    f"{name}_p_above": probability_of_improvement(a, b)})
      rows.append(row)
  return rows


def _verdict(row: dict, name: str) -> str:
  low, high = row[f"{name}_diff_ci_low"], row[f"{name}_diff_ci_high"]
  if math.isnan(low):
    return "n/a"
  return "ahead" if low > 0 else "behind" if high < 0 else "level"


def _fmt_diff(row: dict, name: str) -> str:
  diff, low, high = (row[f"{name}_{s}"] for s in ("diff", "diff_ci_low", "diff_ci_high"))
  if math.isnan(low):
    return f"{diff:+.1f} [n/a]"
  return f"{diff:+.1f} [{low:+.1f}, {high:+.1f}]"


def summarize(curves: list[Curve], threshold: float = THRESHOLD) -> dict:
  """Table quantities of one cell (its curves are its seeds): for each of final return, AUC and
  jumpstart the mean over seeds with a 95% Student-t CI, and the steps-to-threshold summary."""
  row = {"seeds": len(curves)}
  for name, fn in QUANTITIES:
    mean, low, high = t_mean_ci([fn(c) for c in curves])
    row.update({f"{name}_mean": mean, f"{name}_ci_low": low, f"{name}_ci_high": high})
  hits = [s for s in (steps_to_threshold(c, threshold) for c in curves) if s is not None]
  row["threshold"] = threshold
  row["threshold_reached"] = len(hits)
  row["steps_to_threshold_median"] = float(np.median(hits)) if hits else math.nan
  return row


def _fmt_ci(row: dict, name: str) -> str:
  mean, low, high = row[f"{name}_mean"], row[f"{name}_ci_low"], row[f"{name}_ci_high"]
  if math.isnan(low):
    return f"{mean:.1f} [n/a]"
  return f"{mean:.1f} [{low:.1f}, {high:.1f}]"


def _fmt_threshold(row: dict) -> str:
  k, n = row["threshold_reached"], row["seeds"]
  if k == 0:
    return f"not reached (0/{n} seeds)"
  return f"{k}/{n} seeds reached; median {row['steps_to_threshold_median']:,.0f}"


def _csv_value(v):
  if isinstance(v, float):
    return "" if math.isnan(v) else f"{v:.10g}"
  return v


def results_table(runs: list[str], out_md: str, out_csv: str, threshold: float = THRESHOLD,
                  baseline: str = BASELINE) -> tuple[str, ...]:
  """Writes the results table (Markdown and CSV) of transfer and pretrain runs, and, when there
  are transfer runs, ``differences.csv`` next to the CSV.

  Transfer rows are per method x direction, pooling seeds over all given runs (two runs that hold
  the same seed of a method are kept apart: see ``_transfer_curves``); pretrain rows are
  per run directory. Per seed: final return = return at the last eval point; AUC = trapezoid area
  under return vs env steps / step span (the mean return over training); jumpstart = return at the
  first eval point; steps to threshold = env steps of the first eval point with return >=
  ``threshold``. Each of the first three is reported as the mean over seeds with a 95% Student-t
  CI; steps to threshold as "k/n seeds reached; median over those k". Then each method
  against ``baseline`` (fine-tuning unless said) in each direction (``differences``): is it
  ahead, behind or level?

  Returns:
    (out_md, out_csv), and the differences CSV's path when there are transfer runs.
  """
  loaded = _load(_expand(runs))
  if not loaded:
    raise ValueError("results_table: none of the given runs has eval rows")
  transfer = _transfer_curves(loaded)
  rows = []
  directions = sorted({c.direction for c in transfer}, key=_direction_key)
  methods = sorted({c.method for c in transfer}, key=_method_key)
  for direction in directions:
    for method in methods:
      cell = [c for c in transfer if c.direction == direction and c.method == method]
      if cell:
        runs_used = ";".join(sorted({c.run for c in cell}))
        rows.append(dict(section="transfer", runs=runs_used, direction=direction, method=method,
                         **summarize(cell, threshold)))
  pretrain_rows = []
  for run in (r for r in loaded if r.kind == "pretrain"):
    for method in sorted({c.method for c in run.curves}, key=_method_key):
      cell = [c for c in run.curves if c.method == method]
      pretrain_rows.append(dict(section="pretrain", runs=run.label,
                                direction=cell[0].direction, method=method,
                                **summarize(cell, threshold)))

  ci = f"{CI_LEVEL:.0%} CI"
  lines = ["# Results", "",
           f"Per seed: **final return** = eval return at the last eval point; **AUC** = trapezoid "
           f"area under eval return vs env steps divided by the step span (the mean return over "
           f"training); **jumpstart** = eval return at the first eval point; **steps to "
           f"threshold** = env steps of the first eval point with return >= {threshold:g}. "
           f"The first three are the mean over seeds [{ci}: Student's t, mean +- t * s.e.; n/a "
           f"with fewer than 2 seeds]; steps to threshold is reported as k/n seeds reached; "
           f"median steps over those that did. To compare two methods, read the differences "
           f"below (paired by seed), not whether two of these intervals overlap.", ""]
  if rows:
    lines += ["## Transfer", "",
              f"| direction | method | seeds | final return [{ci}] | "
              f"AUC (mean return over training) [{ci}] | jumpstart [{ci}] | "
              f"steps to threshold ({threshold:g}) |",
              "|---|---|---:|---:|---:|---:|---|"]
    for row in rows:
      lines.append(f"| {row['direction']} | {row['method']} | {row['seeds']} | "
                   f"{_fmt_ci(row, 'final_return')} | {_fmt_ci(row, 'auc')} | "
                   f"{_fmt_ci(row, 'jumpstart')} | {_fmt_threshold(row)} |")
    lines.append("")
  diff_rows = differences(transfer, baseline)
  if diff_rows:
    other = "fine-tuning" if baseline == BASELINE else baseline
    lines += [f"## Differences from {other}", "",
              f"Each method against {other} ("
              + ("the paper's baseline; " if baseline == BASELINE else "")
              + f"at the same actor-anchor weight) in each direction: the difference of the means "
              f"over seeds [{ci}: Student's t interval of the per-seed differences where both "
              f"hold the same seeds (**paired**: seed s of each starts from the same LLP seed), "
              f"else Welch's; not a bootstrap, whose intervals are too narrow for a few seeds], "
              f"and P(above): the probability that a seed "
              f"of the method ends above a seed of {other} (ties count half; the probability of "
              f"improvement of Agarwal et al., 2021). The method is **ahead** or **behind** where "
              f"the interval excludes 0, else level.", "",
              f"| direction | method | vs | seeds | final return difference [{ci}] | "
              f"P(above), final | AUC difference [{ci}] | final / AUC |",
              "|---|---|---|---:|---:|---:|---:|---|"]
    for row in diff_rows:
      lines.append(f"| {row['direction']} | {row['method']} | {row['baseline']} | "
                   + (f"{row['seeds']} paired | " if row["paired"] else
                      f"{row['seeds']} / {row['baseline_seeds']} | ")
                   + f"{_fmt_diff(row, 'final_return')} | {row['final_return_p_above']:.2f} | "
                   f"{_fmt_diff(row, 'auc')} | "
                   f"{_verdict(row, 'final_return')} / {_verdict(row, 'auc')} |")
    lines.append("")
  if pretrain_rows:
    lines += ["## Pretraining (source task)", "",
              f"| run | seeds | final return [{ci}] | steps to threshold ({threshold:g}) |",
              "|---|---:|---:|---|"]
    for row in pretrain_rows:
      name = row["runs"] if row["method"] == "pretrain" else f"{row['runs']} ({row['method']})"
      lines.append(f"| {name} | {row['seeds']} | {_fmt_ci(row, 'final_return')} | "
                   f"{_fmt_threshold(row)} |")
    lines.append("")
  _makedirs_for(out_md)
  with open(out_md, "w") as f:
    f.write("\n".join(lines))
  _makedirs_for(out_csv)
  with open(out_csv, "w", newline="") as f:
    writer = csv.DictWriter(f, CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows + pretrain_rows:
      writer.writerow({k: _csv_value(v) for k, v in row.items()})
  if not transfer:
    return out_md, out_csv
  out_diff = os.path.join(os.path.dirname(out_csv), "differences.csv")
  with open(out_diff, "w", newline="") as f:
    writer = csv.DictWriter(f, DIFF_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in diff_rows:
      writer.writerow({k: _csv_value(v) for k, v in row.items()})
  return out_md, out_csv, out_diff


# Entry points ----------------------------------------------------------------------------------

def make_figures(runs: list[str] | None = None, out_dir: str = os.path.join("runs", "figures"),
                 root: str = "runs", threshold: float = THRESHOLD,
                 baseline: str | None = None) -> list[str]:
  """Figure 2, Figure 3 and the results table of ``runs`` (None or []: every run under ``root``;
  a folder that is not itself a run stands for the runs below it).

  Writes ``figure2_pretrain.png``, ``figure3_transfer.png``, ``results.md`` and ``results.csv``
  (and, with transfer runs, ``differences.csv``) into ``out_dir``; a figure with no runs of its
  kind is skipped with a printed note. ``baseline``: the method the others are compared with
  (None: fine-tuning where the runs have it; a name they lack is an error before anything is
  written).

  Returns:
    The paths written.

  Raises:
    ValueError: when no runs are found, or when the runs have no ``baseline`` method.
  """
  paths = discover_runs(root) if not runs else _expand(runs)   # [] (bare --runs) as None
  where = root if not runs else ", ".join(runs)
  loaded = _load(paths)
  if not loaded:
    raise ValueError(f"no runs found under {where.rstrip('/')}/: run `make pretrain` first")
  pretrain = [r.path for r in loaded if r.kind == "pretrain"]
  transfer = [r.path for r in loaded if r.kind != "pretrain"]
  curves = _transfer_curves(loaded)
  if baseline is not None:
    check_baseline(curves, baseline)
  apart = sorted({_split_label(c.method)[0] for c in curves} - {""})
  if apart:
    print(f"figures: note: {', '.join(apart)} hold the same seeds of a method: its curves are "
          f"kept apart by run, labelled 'RUN{RUN_SEP}METHOD'")
  written = []
  if pretrain:
    written.append(figure_pretrain(pretrain, os.path.join(out_dir, "figure2_pretrain.png"),
                                   threshold=threshold))
  else:
    print("figures: no pretrain runs: skipping figure2_pretrain.png")
  if transfer:
    written.append(figure_transfer(transfer, os.path.join(out_dir, "figure3_transfer.png")))
  else:
    print("figures: no transfer runs: skipping figure3_transfer.png")
  written.extend(results_table(pretrain + transfer, os.path.join(out_dir, "results.md"),
                               os.path.join(out_dir, "results.csv"), threshold=threshold,
                               baseline=baseline or BASELINE))
  return written


def main(argv: list[str] | None = None) -> int:
  """CLI: ``python -m hyperjax.figures [--runs DIR ...] [--out DIR]``."""
  parser = argparse.ArgumentParser(prog="hyperjax figures", description=__doc__.splitlines()[0])
  parser.add_argument("--runs", nargs="+", default=None,
                      help="run directories, or folders of runs (default: all under --root)")
  parser.add_argument("--root", default="runs", help="where to discover runs (default: runs)")
  parser.add_argument("--out", default=None, help="output folder (default: <root>/figures)")
  parser.add_argument("--threshold", type=float, default=THRESHOLD,
                      help=f"solve threshold of the eval return (default: {THRESHOLD:g})")
  parser.add_argument("--baseline", default=None, metavar="METHOD", help=BASELINE_HELP)
  args = parser.parse_args(argv)
  out_dir = args.out or os.path.join(args.root, "figures")
  try:
    written = make_figures(args.runs, out_dir, root=args.root, threshold=args.threshold,
                           baseline=args.baseline)
  except ValueError as e:
    print(f"hyperjax figures: {e}", file=sys.stderr)
    return 2
  for path in written:
    print(path)
  return 0


if __name__ == "__main__":
  sys.exit(main())
