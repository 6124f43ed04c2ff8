"""The forty-first GPU session's rows (BENCHMARKS.md, "Forty-first GPU session"), from the raw files
here: `python docs/gpu-2026-12-22-s41/seeds.py` prints
- each transfer run's eval return at its start (16.4k env steps), at the first trained evaluation
  (144.4k), at 1.04M and at the last evaluation (2.06M), its lowest trained one, and the final
  task velocity;
- per method, the mean of the 20 runs at those points, and how many of the runs that start from a
  running gait (start above 2,500) end below their start;
- each pretraining run's compile time, when 6,000 was known and at which snapshot, and its final
  eval return."""
import collections
import csv
import io
import os
import re
import tarfile

HERE = os.path.dirname(os.path.abspath(__file__))
POINTS = {"start": 16384, "first": 144384, "1.04M": 1040384, "last": 2064384}


def metrics(here, tgz):
  with tarfile.open(os.path.join(here, tgz)) as tar:
    member = next(m for m in tar.getmembers() if m.name.endswith("metrics.csv"))
    return list(csv.DictReader(io.TextIOWrapper(tar.extractfile(member))))


def transfer_rows(here, tgzs):
  """Prints each transfer run's row and each method's means (the forty-second GPU session's
  seeds.py calls this too)."""
  for tgz in tgzs:
    runs = collections.defaultdict(dict)
    for r in metrics(here, tgz):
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


def pretrain_rows():
  for seed in range(5):
    log = open(os.path.join(HERE, f"call{3 if seed == 0 else 4 if seed < 3 else 5}"
                            f"-pre-seed{seed}.log")).read()
    compiled = re.search(r"programs compiled in ([\d.]+)s", log).group(1)
    known = re.search(r"mean eval return ([\d.]+) at ([\d.]+M) env steps, known after ([\d.]+)s",
                      log)
    final = re.search(r"final eval return ([\d.]+)", log).group(1)
    steps = re.findall(r"env steps ([\d.]+M)/", log)[-1]
    print(f"pretrain seed {seed}: compile {compiled} s; "
          + (f"6,000 known after {known.group(3)} s ({known.group(1)} at {known.group(2)})"
             if known else "no 6,000")
          + f"; stopped at {steps}, final eval return {final}")


if __name__ == "__main__":
  transfer_rows(HERE, ["call1-tr-goal-hlp.tgz", "call2-tr-goal-finetune.tgz"])
  pretrain_rows()
