"""The forty-third GPU session's rows (BENCHMARKS.md, "Forty-third GPU session"), from the raw
files here: `python docs/gpu-2026-12-22-s43/seeds.py` prints
- each transfer run of calls 1 and 2 (the paper's method, no anchor, 2.06M env steps): its eval
  return at its start (16.4k env steps), at the first trained evaluation (144.4k), at 1.04M and
  at the last evaluation (2.06M), its lowest trained one, and the final task velocity; per
  method, the mean of the 20 runs at those points;
- the same runs' means at 1.04M next to the thirty-sixth session's runs of 1.04M (the same LLP,
  seeds, preset and options, one program for both methods);
- each pretraining run's compile time, its best and its final evaluation, and where it stopped;
- each hierarchy variant of call 4 (2 seeds x 4 directions each), its mean eval return at every
  evaluation it reached, next to call 1's HLP runs of the same seeds at the same env steps."""
import collections
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
# The transfer rows are printed as in the forty-first session's seeds.py (the same columns).
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import pretrain_line, session  # noqa: E402

s41 = session("gpu-2026-12-22-s41")
S36 = os.path.join(HERE, os.pardir, "gpu-2026-12-21-s36")


def returns(here, tgz):
  """{(method, direction, seed): {env_steps: eval_return}} of a run's metrics."""
  runs = collections.defaultdict(dict)
  for r in s41.metrics(here, tgz):
    if r["eval_return"]:
      runs[(r["method"], r["direction"], int(r["seed"]))][int(r["env_steps"])] = float(
          r["eval_return"])
  return runs


def by_method(runs, steps):
  means = collections.defaultdict(list)
  for (method, _, _), rs in runs.items():
    means[method].append(rs[steps])
  return {m: statistics.mean(v) for m, v in sorted(means.items())}


s41.transfer_rows(HERE, ["call1-tr-goal-hlp.tgz", "call2-tr-goal-finetune.tgz"])

at = s41.POINTS["1.04M"]
now = {**returns(HERE, "call1-tr-goal-hlp.tgz"), **returns(HERE, "call2-tr-goal-finetune.tgz")}
then = returns(S36, "call3-tr-goal.tgz")
for method in ("hlp", "finetune"):
  for direction in ("+x", "-x", "+y", "-y", "all"):
    def mean(runs):
      return statistics.mean(rs[at] for (m, d, _), rs in runs.items()
                             if m == method and direction in (d, "all"))
    print(f"at 1.04M {method:8s} {direction:3s}: this run {mean(now):7,.0f}, "
          f"the thirty-sixth session's {mean(then):7,.0f}")
print()

for seed in (7, 8):
  print(pretrain_line(open(os.path.join(HERE, f"call3-pre-seed{seed}.log")).read(), seed))
print()

hlp = returns(HERE, "call1-tr-goal-hlp.tgz")
for name in ("film", "depth3", "mixture"):
  runs = returns(HERE, f"call4-var-{name}.tgz")
  seeds = sorted({s for (_, _, s) in runs})
  points = sorted(set.intersection(*(set(rs) for rs in runs.values())))
  base = {k: rs for k, rs in hlp.items() if k[2] in seeds}
  cells = [f"{s / 1000:.1f}k {by_method(runs, s).popitem()[1]:7,.0f} / {by_method(base, s)['hlp']:7,.0f}"
           for s in points]
  print(f"variant {name:7s} ({len(runs)} runs, seeds {seeds}; variant / call 1's hlp): "
        + "  ".join(cells))
