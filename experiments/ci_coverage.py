"""How often the results table's 95% intervals hold the true value, for a few seeds.

Draws SAMPLES sets of N per-seed differences from a normal distribution of mean 0 and counts how
often each interval holds 0: ``hyperjax.figures.bootstrap_mean_ci`` (the percentile bootstrap,
9999 resamples, of the results table until 2026-12-24) and ``hyperjax.figures.difference_ci``
(Student's t, paired: the differences section; the table's ``t_mean_ci`` is the same interval).
A 95% interval should hold it 95% of the time.

  python experiments/ci_coverage.py [--seeds 5,10] [--samples 4000]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))
from hyperjax.figures import bootstrap_mean_ci, difference_ci  # noqa: E402


def coverage(n: int, samples: int, seed: int = 0) -> tuple[float, float]:
  """(bootstrap coverage, t coverage) of 0 over ``samples`` normal samples of ``n`` values."""
  rng = np.random.default_rng(seed)
  boot = t = 0
  for i in range(samples):
    d = rng.normal(size=n)
    _, low, high = bootstrap_mean_ci(d, seed=i)
    boot += low <= 0.0 <= high
    _, low, high = difference_ci(d, np.zeros(n), paired=True)
    t += low <= 0.0 <= high
  return boot / samples, t / samples


def main(argv=None) -> int:
  p = argparse.ArgumentParser(prog="ci_coverage.py", description=__doc__.splitlines()[0])
  p.add_argument("--seeds", default="5,10", help="comma-separated sample sizes (default: 5,10)")
  p.add_argument("--samples", type=int, default=4000, help="samples per size (default: 4000)")
  args = p.parse_args(argv)
  try:
    sizes = [int(s) for s in args.seeds.split(",")]
  except ValueError:
    p.error(f"--seeds: expected comma-separated integers, got {args.seeds!r}")
  if any(n < 2 for n in sizes):
    p.error(f"--seeds: each size must be at least 2, got {args.seeds!r}")
  if args.samples < 1:
    p.error(f"--samples must be positive, got {args.samples}")
  print("| seeds | percentile bootstrap (the table's until 2026-12-24) | Student's t (now) |")
  print("|---:|---:|---:|")
  for n in sizes:
    boot, t = coverage(n, args.samples)
    print(f"| {n} | {boot:.1%} | {t:.1%} |")
  return 0


if __name__ == "__main__":
  sys.exit(main())
