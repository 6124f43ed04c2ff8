"""The fifty-second GPU session's rows (BENCHMARKS.md, "Fifty-second GPU session"), from the raw
files here: `python docs/gpu-2026-12-24-s52/seeds.py` prints each pretraining run of calls 1-3
(seeds 19-22, the fast preset, one seed, `--time-limit 125 --target-return 6000 --trace-cache`):
its row as the forty-third to fifty-first sessions' scripts print it, whether its four programs
were loaded from the trace cache, and the env steps at which its chunks' eval return first
passes 2,000, 4,000 and 5,000."""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import first_above, pretrain_line  # noqa: E402

for call, seed in ((1, 19), (1, 20), (2, 21), (3, 22)):
  log = open(os.path.join(HERE, f"call{call}-pre-s{seed}.log")).read()
  print(pretrain_line(log, seed))
  loaded = "loaded from the trace cache, not traced" in log
  print(f"  programs {'loaded from the trace cache' if loaded else 'traced'}; chunks' eval "
        "return first above " + first_above(log))
