"""The forty-fifth GPU session's rows (BENCHMARKS.md, "Forty-fifth GPU session"), from the raw
files here: `python docs/gpu-2026-12-24-s45/seeds.py` prints
- each transfer run of calls 1 and 2 (weight 0.4, ten seeds, 1.04M env steps): its eval return
  at its start (16.4k env steps), at the first trained evaluation (144.4k) and at its end
  (1.04M), its lowest trained one and its final task velocity; per method, the mean of the 40
  runs, and how many end moving along their direction;
- per direction and method, the mean of seeds 0-4 and of seeds 5-9, next to the thirty-seventh
  session's runs of seeds 0-4 (the same LLP, preset and weight; H100), and the width of the ten
  seeds' 95% interval (`make figures`' percentile bootstrap) against those five seeds';
- each hierarchy variant of call 3 (2 seeds x 4 directions), its mean eval return at every
  evaluation, next to the forty-third session's call 1 (the Hadamard HLP, no anchor) for the
  same seeds at the same env steps; each run's final return and its first chunk's training
  reward per step;
- call 4's pretraining run: compile, best and final evaluation, where it stopped."""
import collections
import csv
import io
import os
import statistics
import sys
import tarfile

HERE = os.path.dirname(os.path.abspath(__file__))
DOCS = os.path.join(HERE, os.pardir)
sys.path.insert(0, os.path.join(DOCS, os.pardir))
from hyperjax.figures import bootstrap_mean_ci  # noqa: E402  (the interval `make figures` prints)
from docs.sessions import pretrain_line  # noqa: E402

START, FIRST, END = 16384, 144384, 1040384
DIRECTIONS = ("+x", "-x", "+y", "-y")


def metrics(here, tgz):
  """The rows of every metrics.csv in a tarball (call 3's holds one per variant)."""
  with tarfile.open(os.path.join(here, tgz)) as tar:
    return [r for m in tar.getmembers() if m.name.endswith("metrics.csv")
            for r in csv.DictReader(io.TextIOWrapper(tar.extractfile(m)))]


def rows(here, tgz):
  """{(method, direction, seed): {env_steps: metrics row}} of a run's metrics."""
  runs = collections.defaultdict(dict)
  for r in metrics(here, tgz):
    if r["eval_return"]:
      runs[(r["method"].split("-anchor")[0], r["direction"], int(r["seed"]))][
          int(r["env_steps"])] = r
  return runs


def ret(runs, steps):
  return {k: float(rs[steps]["eval_return"]) for k, rs in runs.items() if steps in rs}


now = {**rows(HERE, "call1-tr-hlp.tgz"), **rows(HERE, "call2-tr-finetune.tgz")}
for method in ("hlp", "finetune"):
  mine = {k: rs for k, rs in now.items() if k[0] == method}
  along = 0
  for (_, direction, seed), rs in sorted(mine.items()):
    lowest = min(float(r["eval_return"]) for s, r in rs.items() if s > START)
    vel = float(rs[END]["eval_task_velocity"])
    along += vel > 0
    print(f"{method:8s} {direction} seed {seed}  "
          + "  ".join(f"{name} {float(rs[s]['eval_return']):7,.0f}"
                      for name, s in (("start", START), ("first", FIRST), ("end", END)))
          + f"  lowest {lowest:7,.0f}  task vel {vel:+.2f}")
  finals = list(ret(mine, END).values())
  print(f"{method}: mean of {len(finals)} runs at 1.04M {statistics.mean(finals):,.1f} "
        f"(min {min(finals):,.1f}, max {max(finals):,.1f}); {along} of {len(finals)} end moving "
        "along their direction\n")

then = rows(os.path.join(DOCS, "gpu-2026-12-21-s37"), "call3-anchor04-tr-goal.tgz")
for direction in DIRECTIONS:
  for method in ("hlp", "finetune"):
    def finals(runs, seeds):
      return [v for (m, d, s), v in ret(runs, END).items()
              if m == method and d == direction and s in seeds]
    ten, five_then = finals(now, range(10)), finals(then, range(5))
    _, lo, hi = bootstrap_mean_ci(ten)
    _, lo5, hi5 = bootstrap_mean_ci(five_then)
    print(f"{direction} {method:8s}: seeds 0-4 {statistics.mean(finals(now, range(5))):7,.0f}, "
          f"seeds 5-9 {statistics.mean(finals(now, range(5, 10))):7,.0f}, all ten "
          f"{statistics.mean(ten):7,.0f} [{lo:,.0f}, {hi:,.0f}]; the thirty-seventh session's "
          f"seeds 0-4 {statistics.mean(five_then):7,.0f} [{lo5:,.0f}, {hi5:,.0f}]; interval "
          f"width {(hi - lo) / (hi5 - lo5):.2f}x")
print()

hadamard = rows(os.path.join(DOCS, "gpu-2026-12-22-s43"), "call1-tr-goal-hlp.tgz")
variants = rows(HERE, "call3-variants.tgz")
for name in ("film-pre", "lora", "bias"):
  runs = {k: rs for k, rs in variants.items() if k[0] == f"hlp-{name}"}
  seeds = sorted({s for (_, _, s) in runs})
  points = sorted(set.intersection(*(set(rs) for rs in runs.values())))
  base = {k: rs for k, rs in hadamard.items() if k[2] in seeds}
  cells = [f"{s / 1000:.1f}k {statistics.mean(ret(runs, s).values()):7,.0f} / "
           f"{statistics.mean(ret(base, s).values()):7,.0f}" for s in points]
  print(f"variant {name:8s} ({len(runs)} runs, seeds {seeds}; variant / Hadamard): "
        + "  ".join(cells))
  for (_, direction, seed), rs in sorted(runs.items()):
    first = rs[START]
    print(f"  {direction} seed {seed}: final {float(rs[points[-1]]['eval_return']):7,.1f}; first "
          f"chunk training reward {float(first['train_reward']):+.2f}, critic loss "
          f"{float(first['critic_loss']):.1f}, Q {float(first['q']):+.1f}")
print()

print(pretrain_line(open(os.path.join(HERE, "call4-pre-s9.log")).read(), 9))
