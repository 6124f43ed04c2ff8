"""The fifty-ninth GPU session's rows (BENCHMARKS.md, "Fifty-ninth GPU session"), from the raw
files here: `python docs/gpu-2026-12-25-s59/seeds.py` prints
- seeds 74-82 (`--time-limit 125 --target-return 6000 --target-check 1000 --final-eval-envs 256
  --trace-cache`; 74 cold, filling the cache, 75-82 loaded), their rows as the fifty-sixth
  session's script prints them (a check's return is over 256 episodes, a row's over 16);
- each run's saved params over 1,024 episodes (`hyperjax evaluate --episodes 1024` on the H200;
  seed 82's on this project's CPU, its LLP fetched) against the 256-episode final evaluation the
  run ended with;
- seeds 74 and 75: `hyperjax evaluate --episodes 256` (the same 256 initial states as the final
  evaluation, in another program) against that final evaluation;
then the tallies: how many knew 6,000 within 120 s, and the sessions' totals; and on the CPU
seed 82's params over 64 episodes, alone and twice in one command, against the first 64 of its
1,024 (`evaluate` repeats itself; another batch size does not)."""
import functools
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import (evaluated, final_return, paired_interval,  # noqa: E402
                           print_check_rows, print_tally, run_log)

CALLS = {74: 1, 75: 1, 76: 2, 77: 2, 78: 2, 79: 3, 80: 3, 81: 3, 82: 4}
# single-seed runs of the preset before this session, and those within 120 s
EARLIER = (83, 30)
EVALUATE = ["call1-ev1024-s74-75", "call2-ev1024-s76-78", "call3-ev1024-s79-81"]
CHECKED = 256   # --final-eval-envs
policies = functools.partial(evaluated, HERE)
interval = paired_interval


def final_of(seed):
  return final_return(run_log(HERE, CALLS[seed], seed))


within, loaded_within, loaded_runs, gaps = print_check_rows(HERE, CALLS, CHECKED)

scored = {p["seed"]: (p, "H200") for name in EVALUATE for p in policies(name)}
scored[82] = (policies("cpu-ev-s82-1024")[0], "CPU")
print()
print(f"each run's saved params over 1,024 episodes against its {CHECKED}-episode final "
      "evaluation:")
final_minus = []
for seed in CALLS:
  p, where = scored[seed]
  final = final_of(seed)
  final_minus.append(final - p["mean_return"])
  print(f"  seed {seed}: final {final:,.1f}; 1,024 episodes ({where}) {p['mean_return']:,.1f} "
        f"+- {p['stderr']:.1f} (s.e.), {p['ended_early']} ended early; final minus 1,024 "
        f"{final - p['mean_return']:+,.1f}")
print(f"  final ({CHECKED}) minus 1,024 over the {len(final_minus)} runs: {interval(final_minus)}")

print()
print(f"`hyperjax evaluate --episodes {CHECKED}` (the final evaluation's initial states, the "
      "evaluate program) against the run's own final evaluation:")
for p in policies("call1-ev256-s74-75"):
  final = final_of(p["seed"])
  print(f"  seed {p['seed']}: evaluate {p['mean_return']:,.1f}, final {final:,.1f}, "
        f"evaluate minus final {p['mean_return'] - final:+,.1f}")

print()
print_tally(within, loaded_within, loaded_runs, gaps, len(CALLS), EARLIER)
held = [s for t, s in within if scored[s][0]["mean_return"] >= 6000]
print(f"of the {len(within)} within 120 s, {len(held)} hold 6,000 over 1,024 episodes (seeds "
      + ", ".join(map(str, held)) + ")")

print()
alone = policies("cpu-ev-s82-64-alone")[0]["episode_returns"]
twice = [p["episode_returns"] for p in policies("cpu-ev-s82-64-twice")]
first = policies("cpu-ev-s82-1024")[0]["episode_returns"][:64]
print("the CPU (this project's 2-core machine, 2026-12-25), seed 82's params over 64 episodes: "
      "alone against each of two in one command, |difference| up to "
      f"{max(abs(x - y) for t in twice for x, y in zip(alone, t)):.3g}; against the first 64 of "
      f"1,024, {sum(abs(x - y) > 1e-3 for x, y in zip(alone, first))} of 64 differ")
