"""The fifty-seventh GPU session's rows (BENCHMARKS.md, "Fifty-seventh GPU session"), from the raw
files here: `python docs/gpu-2026-12-25-s57/seeds.py` prints
- seeds 56-62 (`--time-limit 125 --target-return 6000 --target-check 1000 --trace-cache`; 56
  cold, filling the cache, 57-62 loaded), their rows as the fifty-sixth session's script prints
  them;
- `hyperjax evaluate` of each run's saved params over 1,024 episodes (initial states from
  PRNGKey(0), the same for every policy): the score against the 16-episode one the run stopped
  on (a check's or the final evaluation's), and how often a 16-episode measure of that policy
  would read 6,000 or more (the 1,024 episodes as 64 disjoint blocks of 16: each block is 16
  independent initial states, as a check's are);
- the default precision against `highest` (float32 dots), paired by episode;
- the thirty-sixth session's LLP over 1,024 episodes against its CPU scores over 256;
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

CALLS = {56: 1, 57: 1, 58: 2, 59: 3, 60: 3, 61: 3, 62: 4}
# single-seed runs of the preset before this session, and those within 120 s
EARLIER = (65, 21)
DEFAULT = ["call1-ev-default", "call2-ev-default-s58", "call3-ev-default-s59-61",
           "call4-ev-default-s62"]
CPU_256 = {0: 7008.8, 1: 5977.7}   # docs/gpu-2026-12-21-s36/evaluate-256-cpu.json, this CPU
BLOCK = 16
policies = functools.partial(evaluated, HERE)
interval = paired_interval


def key(p):
  return (os.path.basename(p["run"]).replace(".tgz", ""), p["seed"])


with contextlib.redirect_stdout(io.StringIO()) as rows_text:
  within, loaded_within, loaded_runs, gaps, diffs = check_runs(HERE, CALLS)
print(rows_text.getvalue(), end="")

default = {key(p): p for name in DEFAULT for p in policies(name)}
highest = {key(p): p for p in policies("call2-ev-highest")}
print()
print("each run's saved params over 1,024 episodes (default precision) against the 16-episode "
      "score it stopped on:")
stopped_on = []
for seed, call in CALLS.items():
  log = open(os.path.join(HERE, f"call{call}-pre-s{seed}.log")).read()
  final = float(re.search(r"final eval return ([\d.]+)", log).group(1))
  by_check = "(the params at the chunk's end, checked at once)" in log
  p = default[f"pre-s{seed}", seed]
  returns = p["episode_returns"]
  blocks = [sum(returns[i:i + BLOCK]) / BLOCK for i in range(0, len(returns), BLOCK)]
  share = sum(b >= 6000 for b in blocks)
  stopped_on.append((by_check, final - p["mean_return"]))
  print(f"  seed {seed}: {'a check reached 6,000' if by_check else 'final evaluation'} "
        f"{final:,.1f}; 1,024 episodes {p['mean_return']:,.1f} +- {p['stderr']:.1f} (s.e.), "
        f"{p['ended_early']} ended early; 16 minus 1,024: {final - p['mean_return']:+,.1f}; "
        f"{share} of {len(blocks)} blocks of 16 read 6,000 or more (blocks {min(blocks):,.0f} "
        f"to {max(blocks):,.0f})")
checked = [d for c, d in stopped_on if c]
held = sum(default[f"pre-s{s}", s]["mean_return"] >= 6000
           for s, (c, _) in zip(CALLS, stopped_on) if c)
print(f"  the {len(checked)} runs stopped by a check: 16 minus 1,024 {interval(checked)}; {held} "
      "of them 6,000 or more over 1,024")

print()
print("highest minus default, the same 1,024 initial states (paired by episode):")
for k, h in highest.items():
  d = default[k]
  per = [a - b for a, b in zip(h["episode_returns"], d["episode_returns"])]
  print(f"  {k[0]} seed {k[1]}: highest {h['mean_return']:,.1f}, default {d['mean_return']:,.1f}, "
        f"{interval(per)}; {sum(abs(x) > 1e-3 for x in per)} of {len(per)} episodes differ")

print()
print("the thirty-sixth session's LLP (docs/gpu-2026-12-21-s36/pre.tgz), 1,024 episodes on the "
      "H200 against 256 on this project's CPU:")
for seed, cpu in CPU_256.items():
  p = default["pre", seed]
  print(f"  seed index {seed}: {p['mean_return']:,.1f} +- {p['stderr']:.1f} against {cpu:,.1f} "
        f"({p['mean_return'] - cpu:+,.1f})")

print()
print_tally(within, loaded_within, loaded_runs, gaps, len(CALLS), EARLIER)
