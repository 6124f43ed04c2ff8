"""The fiftieth GPU session's rows (BENCHMARKS.md, "Fiftieth GPU session"), from the raw files
here: `python docs/gpu-2026-12-24-s50/seeds.py` prints
- each transfer run of calls 1 and 2 (no anchor, ten seeds, 2.06M env steps, +x and +y) and each
  method's means, runs along their direction and gains from 1.04M to 2.06M; per direction and
  method the means next to the forty-seventh session's ten seeds at 1.04M and the forty-third's
  five at 2.06M, and the paired differences (the forty-eighth session's seeds.py prints these
  rows for -x and -y);
- per direction: how many finals of each method end below the zero-shot LLP's return there (the
  thirty-sixth session's evaluation, `call4-tr-zeroshot.tgz`), and how the two methods' finals
  correlate over the seeds;
- call 3's pretraining run: compile, best chunk evaluation, where it stopped and its final eval
  return (as the forty-third to forty-seventh sessions' scripts print them), and the env steps at
  which its chunks' eval return first passes 2,000, 3,000 and 4,000."""
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DOCS = os.path.join(HERE, os.pardir)
sys.path.insert(0, os.path.join(DOCS, os.pardir))
from docs.sessions import chunk_evals, pretrain_line, session  # noqa: E402

s48 = session("gpu-2026-12-24-s48")
CALLS = ["call1-tr-hlp-px-py.tgz", "call2-tr-ft-px-py.tgz"]
DIRECTIONS = ("+x", "+y")

s48.transfer_summary(HERE, CALLS, "call2-tr-goal-px-py.tgz", DIRECTIONS)
now = {k: v for tgz in CALLS for k, v in s48.rows(HERE, tgz).items()}
zeroshot = s48.rows(os.path.join(DOCS, "gpu-2026-12-21-s36"), "call4-tr-zeroshot.tgz")
for direction in DIRECTIONS:
  shot = statistics.mean(float(rs[min(rs)]["eval_return"]) for (_, d, _), rs in zeroshot.items()
                         if d == direction)
  finals = {m: s48.ret(now, m, direction, range(10), s48.END) for m in ("hlp", "finetune")}
  below = {m: sum(f < shot for f in v) for m, v in finals.items()}
  print(f"{direction}: zero-shot LLP {shot:,.0f}; finals below it: hlp {below['hlp']} of 10, "
        f"finetune {below['finetune']} of 10; the two methods' finals correlate "
        f"{statistics.correlation(finals['hlp'], finals['finetune']):+.2f} over the seeds")
print()

log = open(os.path.join(HERE, "call3-pre-s13.log")).read()
print(pretrain_line(log, 13))
evals = chunk_evals(log)
for level in (2000, 3000, 4000):
  print(f"pretrain seed 13: chunks' eval return first above {level:,} at "
        + next((f"{s} ({r:,.1f})" for r, s in evals if r > level), "none"))
