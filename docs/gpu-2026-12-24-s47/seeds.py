"""The forty-seventh GPU session's rows (BENCHMARKS.md, "Forty-seventh GPU session"), from the raw
files here: `python docs/gpu-2026-12-24-s47/seeds.py` prints
- each transfer run of calls 1 and 2 (no anchor, ten seeds, 1.04M env steps; -x and -y in call
  1, +x and +y in call 2): its eval return at its start (16.4k env steps), at the first trained
  evaluation (144.4k) and at its end (1.04M), its lowest trained one and its final task
  velocity; per method, the mean of the 40 runs, how many end moving along their direction, and
  how many of the runs that start above 2,500 end below their start;
- per direction and method, the mean of seeds 0-4 and of seeds 5-9, next to the thirty-sixth
  session's runs of seeds 0-4 (the same LLP, preset and options; H100), whether those five are
  bitwise the same, and the width of the ten seeds' 95% interval (`make figures`' percentile
  bootstrap) against those five seeds';
- each hierarchy variant of call 3 (2 seeds x 4 directions), its mean eval return at every
  evaluation, next to the forty-third session's call 1 (the Hadamard HLP, no anchor) and its
  cut-off run of the same variant, for the same seeds at the same env steps; each run's final
  return and its first chunk's training reward per step;
- calls 4 and 5's pretraining runs: compile, best and final evaluation, where they stopped."""
import collections
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DOCS = os.path.join(HERE, os.pardir)
sys.path.insert(0, os.path.join(DOCS, os.pardir))
# `make figures`' own interval and readers
from hyperjax.figures import bootstrap_mean_ci, discover_runs  # noqa: E402
from hyperjax.runio import read_metrics, unpack_archive  # noqa: E402
from docs.sessions import pretrain_line  # noqa: E402

START, FIRST, END = 16384, 144384, 1040384
DIRECTIONS = ("+x", "-x", "+y", "-y")


def rows(here, tgz):
  """{(method, direction, seed): {env_steps: metrics row}} of every run in a tarball (call 3's
  holds one per variant), read as `make figures` reads them."""
  runs = collections.defaultdict(dict)
  for run in discover_runs(unpack_archive(os.path.join(here, tgz), "seeds.py")):
    for r in read_metrics(os.path.join(run, "metrics.csv")):
      if r["eval_return"] != "":   # a row with no evaluation keeps it empty
        runs[(r["method"], r["direction"], r["seed"])][r["env_steps"]] = r
  return runs


def ret(runs, steps):
  return {k: float(rs[steps]["eval_return"]) for k, rs in runs.items() if steps in rs}


if __name__ == "__main__":   # the forty-eighth session's seeds.py imports rows()
  now = {**rows(HERE, "call1-tr-goal-mx-my.tgz"), **rows(HERE, "call2-tr-goal-px-py.tgz")}
  for method in ("hlp", "finetune"):
    mine = {k: rs for k, rs in now.items() if k[0] == method}
    along = high = high_below = 0
    for (_, direction, seed), rs in sorted(mine.items()):
      lowest = min(float(r["eval_return"]) for s, r in rs.items() if s > START)
      vel = float(rs[END]["eval_task_velocity"])
      start, end = float(rs[START]["eval_return"]), float(rs[END]["eval_return"])
      along += vel > 0
      high += start > 2500
      high_below += start > 2500 and end < start
      print(f"{method:8s} {direction} seed {seed}  "
            + "  ".join(f"{name} {float(rs[s]['eval_return']):7,.0f}"
                        for name, s in (("start", START), ("first", FIRST), ("end", END)))
            + f"  lowest {lowest:7,.0f}  task vel {vel:+.2f}")
    finals = list(ret(mine, END).values())
    print(f"{method}: mean of {len(finals)} runs at 1.04M {statistics.mean(finals):,.1f} "
          f"(min {min(finals):,.1f}, max {max(finals):,.1f}); {along} of {len(finals)} end moving "
          f"along their direction; of the {high} that start above 2,500, {high_below} end below "
          "their start\n")

  then = rows(os.path.join(DOCS, "gpu-2026-12-21-s36"), "call3-tr-goal.tgz")
  for direction in DIRECTIONS:
    for method in ("hlp", "finetune"):
      def finals(runs, seeds):
        return [v for (m, d, s), v in sorted(ret(runs, END).items())
                if m == method and d == direction and s in seeds]
      ten, five_then = finals(now, range(10)), finals(then, range(5))
      same = sum(now[(method, direction, s)][END]["eval_return"]
                 == then[(method, direction, s)][END]["eval_return"] for s in range(5))
      _, lo, hi = bootstrap_mean_ci(ten)
      _, lo5, hi5 = bootstrap_mean_ci(five_then)
      print(f"{direction} {method:8s}: seeds 0-4 {statistics.mean(finals(now, range(5))):7,.0f}, "
            f"seeds 5-9 {statistics.mean(finals(now, range(5, 10))):7,.0f}, all ten "
            f"{statistics.mean(ten):7,.0f} [{lo:,.0f}, {hi:,.0f}]; the thirty-sixth session's "
            f"seeds 0-4 {statistics.mean(five_then):7,.0f} [{lo5:,.0f}, {hi5:,.0f}] ({same} of 5 "
            f"finals equal); interval width {(hi - lo) / (hi5 - lo5):.2f}x")
  print()

  s43 = os.path.join(DOCS, "gpu-2026-12-22-s43")
  hadamard = rows(s43, "call1-tr-goal-hlp.tgz")
  variants = rows(HERE, "call3-variants.tgz")
  for name, method, cut_tgz in (("depth3", "hlp-depth3", "call4-var-depth3.tgz"),
                                ("mixture", "mixture", "call4-var-mixture.tgz")):
    runs = {k: rs for k, rs in variants.items() if k[0] == method}
    cut = rows(s43, cut_tgz)
    seeds = sorted({s for (_, _, s) in runs})
    points = sorted(set.intersection(*(set(rs) for rs in runs.values())))
    base = {k: rs for k, rs in hadamard.items() if k[2] in seeds}

    def mean_at(r, s):
      v = ret(r, s)
      return f"{statistics.mean(v.values()):7,.0f}" if len(v) == len(runs) else "      -"
    cells = [f"{s / 1000:.1f}k {mean_at(runs, s)} / {mean_at(base, s)} / {mean_at(cut, s)}"
             for s in points]
    print(f"variant {name:8s} ({len(runs)} runs, seeds {seeds}; variant / Hadamard / the "
          "forty-third session's cut-off run): " + "  ".join(cells))
    for (_, direction, seed), rs in sorted(runs.items()):
      first = rs[START]
      print(f"  {direction} seed {seed}: final {float(rs[points[-1]]['eval_return']):7,.1f}; first "
            f"chunk training reward {float(first['train_reward']):+.2f}, critic loss "
            f"{float(first['critic_loss']):.1f}, Q {float(first['q']):+.1f}")
  print()

  for call, seed in ((4, 10), (5, 11)):
    print(pretrain_line(open(os.path.join(HERE, f"call{call}-pre-s{seed}.log")).read(), seed))
