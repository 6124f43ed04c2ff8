"""The forty-second GPU session's rows (BENCHMARKS.md, "Forty-second GPU session"), from the raw
files here: `python docs/gpu-2026-12-22-s42/seeds.py` prints
- each transfer run's eval return at its start (16.4k env steps), at the first trained evaluation
  (144.4k), at 1.04M and at the last evaluation (2.06M), its lowest trained one, and the final
  task velocity;
- per method, the mean of the 20 runs at those points, and how many of the runs that start from a
  running gait (start above 2,500) end below their start;
- each pretraining run's compile time, its best and its last evaluation, and where it stopped."""
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
# The transfer rows are printed as in the forty-first session's seeds.py (the same columns).
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import chunk_evals, session  # noqa: E402

s41 = session("gpu-2026-12-22-s41")

s41.transfer_rows(HERE, ["call3-tr-goal-hlp.tgz", "call4-tr-goal-finetune.tgz"])

for seed in (5, 6):
  # Both runs were stopped by the call's `timeout 150` before their own end, so their logs have no
  # final line: the best and the last evaluation of the log's chunk rows are printed instead.
  log = open(os.path.join(HERE, f"call5-pre-seed{seed}.log")).read()
  compiled = re.search(r"programs compiled in ([\d.]+)s", log).group(1)
  evals = chunk_evals(log)
  steps = re.findall(r"env steps ([\d.]+M)/", log)[-1]
  best = max(evals)
  print(f"pretrain seed {seed}: compile {compiled} s; "
        + ("6,000 reached" if best[0] >= 6000 else "no 6,000")
        + f"; best eval return {best[0]:,.1f} (at {best[1]}), last {evals[-1][0]:,.1f}"
        + f" (at {evals[-1][1]}); {len(evals)} evaluations; stopped during the chunk after {steps}")
