"""The thirty-eighth session's CPU transfer runs (BENCHMARKS.md, "On the CPU: the collapse, and
what holds it"): each run's eval returns in order, then its final task velocity, speed and
episode length. `python docs/cpu-2026-12-21-s38/table.py` prints them all; a path to another
metrics.csv prints that one's (the thirty-ninth session's weight list:
`python docs/cpu-2026-12-21-s38/table.py docs/cpu-2026-12-21-s39/sweep-metrics.csv`)."""
import collections
import csv
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
NAMES = ["base", "fix", "lr3e5-base", "lr3e5-fix", "cw96k-lr3e5", "lr3e6-fix", "anchor04",
         "anchor1", "anchor4", "anchor4-mx-py", "anchor1-mx", "decay"]
for name in sys.argv[1:] or NAMES:
  path = name if name.endswith(".csv") else os.path.join(HERE, f"{name}-metrics.csv")
  rows = list(csv.DictReader(open(path)))
  name = os.path.basename(os.path.dirname(path)) if name.endswith(".csv") else name
  runs = collections.defaultdict(list)
  for r in rows:
    runs[(r["method"], r["direction"])].append(r)
  for (method, direction), rs in sorted(runs.items()):
    rs.sort(key=lambda r: int(r["env_steps"]))
    last = rs[-1]
    print(f"{name:14s} {method:8s} {direction:3s} "
          + " / ".join(f"{float(r['eval_return']):,.0f}" for r in rs)
          + f"  | task vel {float(last['eval_task_velocity']):+.2f} speed "
          f"{float(last['eval_speed']):.2f} length {float(last['eval_length']):.0f}")
