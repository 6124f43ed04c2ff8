"""The forty-second GPU session's rows (BENCHMARKS.md, "Forty-second GPU session"), from the raw files
here: `python docs/gpu-2026-12-22-s42/seeds.py` prints
- each transfer run's eval return at its start (16.4k env steps), at the first trained evaluation
  (144.4k), at 1.04M and at the last evaluation (2.06M), its lowest trained one, and the final
  task velocity;
- per method, the mean of the 20 runs at those points, and how many of the runs that start from a
  running gait (start above 2,500) end below their start;
- each pretraining run's compile time, its best and its last evaluation, and where it stopped."""
import collections
import csv
import io
import os
import re
import tarfile

HERE = os.path.dirname(os.path.abspath(__file__))
POINTS = {"start": 16384, "first": 144384, "1.04M": 1040384, "last": 2064384}


def metrics(tgz):
  with tarfile.open(os.path.join(HERE, tgz)) as tar:
    member = next(m for m in tar.getmembers() if m.name.endswith("metrics.csv"))
    return list(csv.DictReader(io.TextIOWrapper(tar.extractfile(member))))


for tgz in ["call3-tr-goal-hlp.tgz", "call4-tr-goal-finetune.tgz"]:
  runs = collections.defaultdict(dict)
  for r in metrics(tgz):
    if r["eval_return"]:
      runs[(r["method"], r["direction"], int(r["seed"]))][int(r["env_steps"])] = r
  means = collections.defaultdict(list)
  below = gait = 0
  for (method, direction, seed), rs in sorted(runs.items()):
    ret = {k: float(rs[s]["eval_return"]) for k, s in POINTS.items()}
    lowest = min(float(r["eval_return"]) for s, r in rs.items() if s > POINTS["start"])
    vel = float(rs[POINTS["last"]]["eval_task_velocity"])
    print(f"{method:18s} {direction} seed {seed}  "
          + "  ".join(f"{k} {v:7,.0f}" for k, v in ret.items())
          + f"  lowest {lowest:7,.0f}  task vel {vel:+.2f}")
    for k, v in ret.items():
      means[k].append(v)
    if ret["start"] > 2500:
      gait += 1
      below += ret["last"] < ret["start"]
  print(f"{method}: mean of {len(runs)} runs  "
        + "  ".join(f"{k} {sum(v) / len(v):,.1f}" for k, v in means.items())
        + f"; {below} of the {gait} runs that start above 2,500 end below their start\n")

for seed in (5, 6):
  # Both runs were stopped by the call's `timeout 150` before their own end, so their logs have no
  # final line: the best and the last evaluation of the log's chunk rows are printed instead.
  log = open(os.path.join(HERE, f"call5-pre-seed{seed}.log")).read()
  compiled = re.search(r"programs compiled in ([\d.]+)s", log).group(1)
  evals = [(float(v), at) for at, v in re.findall(r"eval return \(at ([\d.]+[kM])\) ([\d.]+)", log)]
  steps = re.findall(r"env steps ([\d.]+M)/", log)[-1]
  best = max(evals)
  print(f"pretrain seed {seed}: compile {compiled} s; "
        + ("6,000 reached" if best[0] >= 6000 else "no 6,000")
        + f"; best eval return {best[0]:,.1f} (at {best[1]}), last {evals[-1][0]:,.1f}"
        + f" (at {evals[-1][1]}); {len(evals)} evaluations; stopped during the chunk after {steps}")
