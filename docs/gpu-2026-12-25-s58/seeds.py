"""The fifty-eighth GPU session's rows (BENCHMARKS.md, "Fifty-eighth GPU session"), from the raw
files here: `python docs/gpu-2026-12-25-s58/seeds.py` prints
- seeds 63-73 (`--time-limit 125 --target-return 6000 --target-check 1000 --final-eval-envs 256
  --trace-cache`; 63 cold, filling the cache, 64-73 loaded), their rows as the fifty-sixth
  session's script prints them (a check's return is over 256 episodes here, a row's over 16);
- each run's saved params over 1,024 episodes (`hyperjax evaluate --episodes 1024` on the H200;
  seed 73's on this project's CPU, its LLP fetched) against the 256-episode final evaluation
  the run ended with, and against the first 256 of those 1,024 episodes: the same initial states
  (`train.episode_keys`), played in a batch of 1,024 rather than 256;
- what the runs that a 16-episode row stopped would have done under this session's rule (with
  --final-eval-envs a row reaching the target is checked over the N episodes first): their
  final evaluation is that check;
- on the CPU, seed 73's params: the first 16 episodes of a batch of 64 against a batch of 16 at
  5 and 100 steps, and the first 256 of 1,024 against a batch of 256 (1,000 steps);
then the tallies: how many knew 6,000 within 120 s, and the sessions' totals."""
import contextlib
import functools
import io
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import check_runs, evaluated, paired_interval, print_tally  # noqa: E402

CALLS = {63: 1, 64: 1, 65: 2, 66: 2, 67: 2, 68: 3, 69: 3, 70: 3, 71: 4, 72: 4, 73: 5}
# single-seed runs of the preset before this session, and those within 120 s
EARLIER = (72, 25)
EVALUATE = ["call1-ev-s63-64", "call2-ev-s65-67", "call3-ev-s68-70", "call4-ev-s71-72"]
CHECKED = 256   # --final-eval-envs
policies = functools.partial(evaluated, HERE)
interval = paired_interval


def mean(xs):
  return sum(xs) / len(xs)


with contextlib.redirect_stdout(io.StringIO()) as rows_text:
  within, loaded_within, loaded_runs, gaps, diffs = check_runs(HERE, CALLS)
print(rows_text.getvalue(), end="")
print(f"a {CHECKED}-episode check minus the 16-episode row scoring the same params, "
      f"{len(diffs)} pairs: {interval(diffs)}; {sum(d > 0 for d in diffs)} above")

scored = {p["seed"]: (p, "H200") for name in EVALUATE for p in policies(name)}
scored[73] = (policies("cpu-ev-s73-1024")[0], "CPU")
print()
print(f"each run's saved params over 1,024 episodes against its {CHECKED}-episode final "
      "evaluation:")
stopped_by, final_minus, batch_minus = {}, [], []
for seed, call in CALLS.items():
  log = open(os.path.join(HERE, f"call{call}-pre-s{seed}.log")).read()
  final = float(re.search(r"final eval return ([\d.]+)", log).group(1))
  by = ("a check" if "(the params at the chunk's end, checked at once)" in log
        else "a row" if "target return 6000 reached" in log else None)
  stopped_by[seed] = by, final
  p, where = scored[seed]
  returns = p["episode_returns"]
  first = mean(returns[:CHECKED])
  blocks = [mean(returns[i:i + CHECKED]) for i in range(0, len(returns), CHECKED)]
  final_minus.append(final - p["mean_return"])
  if where == "H200":
    batch_minus.append(final - first)
  print(f"  seed {seed}: {('stopped by ' + by) if by else 'no stop'}, final {final:,.1f}; "
        f"1,024 episodes ({where}) {p['mean_return']:,.1f} +- {p['stderr']:.1f} (s.e.), "
        f"{p['ended_early']} ended early; final minus 1,024 {final - p['mean_return']:+,.1f}; "
        f"the first {CHECKED} of the 1,024 {first:,.1f} (final minus it "
        f"{final - first:+,.1f}); blocks of {CHECKED}: "
        + ", ".join(f"{b:,.0f}" for b in blocks))
print(f"  final ({CHECKED}) minus 1,024 over the {len(final_minus)} runs: {interval(final_minus)}")
print(f"  final minus the same {CHECKED} initial states in a batch of 1,024, the "
      f"{len(batch_minus)} H200 runs: {interval(batch_minus)}, |difference| "
      f"{min(map(abs, batch_minus)):.1f}-{max(map(abs, batch_minus)):.1f}")
checks = [s for s, (by, _) in stopped_by.items() if by == "a check"]
print(f"  the {len(checks)} runs a {CHECKED}-episode check stopped: 1,024 episodes "
      + ", ".join(f"{scored[s][0]['mean_return']:,.1f}" for s in checks) + f"; "
      f"{sum(scored[s][0]['mean_return'] >= 6000 for s in checks)} of them 6,000 or more")

print()
print(f"the runs a 16-episode row stopped, under this session's rule (a row reaching 6,000 is "
      f"checked over the {CHECKED} episodes first; that check is the final evaluation they "
      "ended with):")
for seed, (by, final) in stopped_by.items():
  if by == "a row":
    log = open(os.path.join(HERE, f"call{CALLS[seed]}-pre-s{seed}.log")).read()
    row = re.search(r"reached: mean eval return ([\d.]+) at ([\d.]+M) env steps, known after "
                    r"([\d.]+)s; stopping at ([\d.]+M)", log)
    done = float(re.search(r"done in ([\d.]+)s", log).group(1))
    print(f"  seed {seed}: row {float(row.group(1)):,.1f} (the params at {row.group(2)}) known "
          f"after {row.group(3)} s; the check of the params at {row.group(4)}: {final:,.1f} at "
          f"{done} s -> " + ("stop, within 120 s" if final >= 6000 and done <= 120 else
                              "stop" if final >= 6000 else "no stop: the run goes on"))

print()
print("the CPU (this project's 2-core machine, 2026-12-25), seed 73's params, the same initial "
      "states in batches of different size:")
for steps in (5, 100):
  a = policies(f"cpu-ev-s73-16-steps{steps}")[0]["episode_returns"]
  b = policies(f"cpu-ev-s73-64-steps{steps}")[0]["episode_returns"][:16]
  print(f"  {steps} steps, 16 episodes alone against the first 16 of 64: |difference| up to "
        f"{max(abs(x - y) for x, y in zip(a, b)):.2g}")
a = policies("cpu-ev-s73-256")[0]["episode_returns"]
b = policies("cpu-ev-s73-1024")[0]["episode_returns"][:256]
print(f"  1,000 steps, 256 alone ({mean(a):,.1f}) against the first 256 of 1,024 "
      f"({mean(b):,.1f}): {sum(abs(x - y) > 1e-3 for x, y in zip(a, b))} of 256 episodes "
      f"differ, by up to {max(abs(x - y) for x, y in zip(a, b)):,.1f}")

print()
print_tally(within, loaded_within, loaded_runs, gaps, len(CALLS), EARLIER)
unchecked = sum(stopped_by[s][0] == "a row" and stopped_by[s][1] < 6000 for _, s in within)
print(f"by the {CHECKED}-episode measure alone (this session's rule): "
      f"{len(within) - unchecked} of {len(CALLS)} within 120 s")
held = [s for t, s in within if scored[s][0]["mean_return"] >= 6000]
print(f"of the {len(within)} within 120 s, {len(held)} hold 6,000 over 1,024 episodes (seeds "
      + ", ".join(map(str, held)) + ")")
