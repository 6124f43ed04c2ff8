"""The fifty-third GPU session's rows (BENCHMARKS.md, "Fifty-third GPU session"), from the raw
files here: `python docs/gpu-2026-12-24-s53/seeds.py` prints
- each transfer run of calls 1 and 2 (actor anchor 0.4, ten seeds, 2.06M env steps, +x and +y)
  and each method's means (the forty-first session's seeds.py prints these rows), how many of a
  method's runs end moving along their direction and how many gain from 1.04M to 2.06M;
- per direction and method: the ten seeds' mean at 1.04M and at 2.06M, seeds 0-4 and 5-9 at
  2.06M, next to the forty-fifth session's ten seeds at 1.04M (the same LLP, preset, weight and
  seeds; their end) and the forty-first's five at 2.06M (the same, seeds 0-4; H100); then the HLP
  minus fine-tuning paired by seed, at 1.04M and at 2.06M [95% t interval, as `make figures`
  gives], for these ten seeds, seeds 0-4 and 5-9, the forty-fifth's ten and the forty-first's five;
- per direction: how many finals of each method end below the zero-shot LLP's return there (the
  thirty-sixth session's evaluation), on how many seeds the HLP ends above fine-tuning, and how
  the two methods' finals correlate over the seeds;
- per direction and method, these finals minus the fiftieth session's unanchored runs of the
  same seeds (the same LLP, preset and env steps), paired by seed [95% t interval];
- both methods' means over the four directions (with the fifty-first session's -x and -y, the
  same weight, seeds and env steps) and the HLP minus fine-tuning over the 40 (seed,
  direction) pairs [95% t interval];
- each pretraining run of calls 3 and 4 (seeds 23-25): its row as the forty-third to
  fifty-second sessions' scripts print it, and the env steps at which its chunks' eval return
  first passes 2,000, 4,000 and 5,000."""
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DOCS = os.path.join(HERE, os.pardir)
sys.path.insert(0, os.path.join(DOCS, os.pardir))
from hyperjax.figures import difference_ci  # noqa: E402  (`make figures`' own interval)
from docs.sessions import (anchored_ten_seeds, first_above, method_rows, pretrain_line,  # noqa: E402
                           ret, session)

METHODS = ("hlp", "finetune")
now = anchored_ten_seeds("gpu-2026-12-24-s53", ["call1-tr-hlp-px-py.tgz", "call2-tr-ft-px-py.tgz"],
                         ("+x", "+y"), ("the fiftieth session's", "gpu-2026-12-24-s50",
                                        ["call1-tr-hlp-px-py.tgz", "call2-tr-ft-px-py.tgz"]))
END, ten = session("gpu-2026-12-22-s41").POINTS["last"], range(10)
s51 = method_rows("gpu-2026-12-24-s51", "call1-tr-hlp-mx-my.tgz", "call2-tr-ft-mx-my.tgz")
both = {**now, **s51}
finals = {m: [v for d in ("+x", "-x", "+y", "-y") for v in ret(both, m, d, ten, END)]
          for m in METHODS}
d, lo, hi = difference_ci(finals["hlp"], finals["finetune"], paired=True)
print(f"weight 0.4, ten seeds at 2.06M in all four directions (+x, +y here, -x, -y the fifty-first "
      f"session's): the HLP {statistics.mean(finals['hlp']):,.0f}, fine-tuning "
      f"{statistics.mean(finals['finetune']):,.0f} over 40 runs each; the HLP minus fine-tuning, "
      f"paired by seed and direction, {d:+,.0f} [{lo:+,.0f}, {hi:+,.0f}]"
      + (" separates" if lo > 0 or hi < 0 else "") + "; the HLP above on "
      f"{sum(h > f for h, f in zip(finals['hlp'], finals['finetune']))} of 40")
print()

for call, seed in ((3, 23), (3, 24), (4, 25)):
  log = open(os.path.join(HERE, f"call{call}-pre-s{seed}.log")).read()
  print(pretrain_line(log, seed))
  print("  chunks' eval return first above " + first_above(log))
