"""The fifty-fourth GPU session's rows (BENCHMARKS.md, "Fifty-fourth GPU session"), from the raw
files here: `python docs/gpu-2026-12-24-s54/seeds.py` prints, for each single-seed pretraining run
of the fast preset (seeds 26-37, `--target-return 6000 --target-check 1000 --trace-cache`):
- its row as the forty-third to fifty-third sessions' scripts print it, and the env steps at which
  its chunks' eval return first passes 2,000, 4,000 and 5,000;
- its target checks: each check's mean eval return, and where the row that scores the same params
  (four chunks later) came before the run stopped, that row's return and the check minus it in
  the row's standard errors (its eval_return_stderr in metrics.csv; both score 16 episodes of
  the same params from the same initial states, in other programs); the seconds the last check
  took (the final row's wall_s minus the last chunk row's, in metrics.csv,
  where a check stopped the run) and the seconds the short checks added (the chunk rows' wall_s
  steps after a check, minus the median step without one); where a check stopped the run, when
  the row scoring the same params would have come without checks (four median steps later, less
  the checks' seconds: an estimate, and that row might have scored below 6,000);
- its env steps/s at its last five chunks (the log's rate);
then the tally: how many knew 6,000 within 120 s, loaded and cold, and the sessions' total."""
import csv
import io
import os
import re
import statistics
import sys
import tarfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import chunk_evals, first_above, pretrain_line  # noqa: E402

CALLS = {26: 1, 27: 1, 28: 1, 29: 2, 30: 2, 31: 2, 32: 3, 33: 3, 34: 3, 35: 4, 36: 4, 37: 5}
CHECK = re.compile(r"target check after chunk (\d+): mean eval return ([\d.]+) at ([\d.]+M) env "
                   r"steps, below")
STOP = re.compile(r"target return 6000 reached: mean eval return ([\d.]+) at ([\d.]+M) env steps "
                  r"\(the params at the chunk's end, checked at once\), known after ([\d.]+)s")
EARLIER = (35, 5)   # single-seed runs of the preset before this session, and those within 120 s


def metrics(call, seed):
  with tarfile.open(os.path.join(HERE, f"call{call}-pre-s{seed}.tgz")) as tar:
    rows = list(csv.DictReader(io.TextIOWrapper(tar.extractfile(f"pre-s{seed}/metrics.csv"))))
  stderr = {int(r["env_steps"]): float(r["eval_return_stderr"]) for r in rows[:-1]}
  return [float(r["wall_s"]) for r in rows[:-1]], float(rows[-1]["wall_s"]), stderr


within, loaded_within, loaded_runs, gaps, diffs = [], 0, 0, [], []
for seed, call in CALLS.items():
  log = open(os.path.join(HERE, f"call{call}-pre-s{seed}.log")).read()
  print(pretrain_line(log, seed))
  print("  chunks' eval return first above " + first_above(log))
  rows = dict((at, v) for v, at in chunk_evals(log))
  checks = [(int(k), float(v), at) for k, v, at in CHECK.findall(log)]
  stop = STOP.search(log)
  chunk_walls, final_wall, stderr = metrics(call, seed)
  cells = []
  for _, value, at in checks:
    later = rows.get(at)
    se = next((e for n, e in stderr.items() if f"{n / 1e6:.2f}M" == at), None)
    cells.append(f"{value:,.1f} at {at}" + (f" (row {later:,.1f}, {value - later:+,.1f}, "
                                             f"{(value - later) / se:+.1f} s.e.)"
                                             if later is not None else " (no row)"))
    if later is not None:
      diffs.append(value - later)
  if stop:
    cells.append(f"{float(stop.group(1)):,.1f} at {stop.group(2)} reached 6,000")
  # row j comes with chunk j + 4 (it scores chunk j's params), so a check after chunk k falls
  # between rows k - 4 and k - 3; the first step is left out (it holds no check: from chunk 4 on)
  steps = {j: b - a for j, (a, b) in enumerate(zip(chunk_walls, chunk_walls[1:])) if j > 0}
  after = {k - 4 for k, _, _ in checks}
  plain = [s for j, s in steps.items() if j not in after]
  extra = [steps[j] - statistics.median(plain) for j in sorted(after) if j in steps]
  last = f"; the stopping check {final_wall - chunk_walls[-1]:.2f} s" if stop else ""
  if stop:   # the row scoring the stopping check's params would have come four chunks later
    rowless = (float(stop.group(3)) - (len(checks) + 1) * statistics.median(extra or [1.43])
               + 4 * statistics.median(plain))
    last += f"; without checks its row would have come at ~{rowless:.1f} s"
  print(f"  {len(checks) + bool(stop)} target check(s): " + ("; ".join(cells) or "none")
        + (f"; the short ones added {', '.join(f'{e:+.2f}' for e in extra)} s" if extra else "")
        + last)
  rates = [int(r) for r in re.findall(r"(\d+)k steps/s", log)][-5:]
  print(f"  {min(rates):,}-{max(rates):,}k env steps/s at its last five chunks")
  if stop:
    gaps.append(final_wall - chunk_walls[-1])
  cached = "loaded from the trace cache" in log
  loaded_runs += cached
  if stop and float(stop.group(3)) <= 120.0:
    within.append((float(stop.group(3)), seed))
    loaded_within += cached
print()
print(f"{len(within)} of {len(CALLS)} knew 6,000 within 120 s (seeds "
      + ", ".join(f"{s} after {t} s" for t, s in sorted(within)) + f"); {loaded_within} of the "
      f"{loaded_runs} loaded from the trace cache, {len(within) - loaded_within} of the "
      f"{len(CALLS) - loaded_runs} cold")
print(f"stopping checks {min(gaps):.2f}-{max(gaps):.2f} s; short checks minus the row of the same "
      f"params {min(diffs):+,.1f} to {max(diffs):+,.1f} ({len(diffs)} pairs, mean "
      f"{statistics.mean(diffs):+,.1f})")
print(f"all sessions' single-seed runs of the preset: {EARLIER[1] + len(within)} of "
      f"{EARLIER[0] + len(CALLS)} within 120 s")
