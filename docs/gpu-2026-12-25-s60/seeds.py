"""The sixtieth GPU session's rows (BENCHMARKS.md, "Sixtieth GPU session"), from the raw files
here: `python docs/gpu-2026-12-25-s60/seeds.py` prints
- seeds 83-89 (`--time-limit 135 --target-return 6000 --target-check 2000 --final-eval-envs 256
  --trace-cache`; 83 cold, filling the cache, 84-89 loaded), their rows as the fifty-sixth
  session's script prints them (a check's return is over 256 episodes, a row's over 16);
- each run's saved params over 1,024 episodes (`hyperjax evaluate --episodes 1024` on the H200)
  against the 256-episode final evaluation the run ended with;
then the tallies: how many knew 6,000 within 120 s, and the sessions' totals. The margin's replay
is docs/gpu-2026-12-25-s59/margins.py's (`python docs/gpu-2026-12-25-s59/margins.py
gpu-2026-12-25-s60 --margins 2000,1500,1000,800,500`)."""
import functools
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import (evaluated, final_return, paired_interval,  # noqa: E402
                           print_check_rows, print_tally, run_log)

CALLS = {83: 1, 84: 1, 85: 2, 86: 2, 87: 2, 88: 3, 89: 3}
# single-seed runs of the preset before this session, and those within 120 s
EARLIER = (92, 32)
EVALUATE = ["call1-ev1024-s83-84", "call2-ev1024-s85-87", "call3-ev1024-s88-89"]
CHECKED = 256   # --final-eval-envs
policies = functools.partial(evaluated, HERE)


def final_of(seed):
  return final_return(run_log(HERE, CALLS[seed], seed))


within, loaded_within, loaded_runs, gaps = print_check_rows(HERE, CALLS, CHECKED)

scored = {p["seed"]: p for name in EVALUATE for p in policies(name)}
print()
print(f"each run's saved params over 1,024 episodes (H200) against its {CHECKED}-episode final "
      "evaluation:")
final_minus = []
for seed in CALLS:
  p, final = scored[seed], final_of(seed)
  final_minus.append(final - p["mean_return"])
  print(f"  seed {seed}: final {final:,.1f}; 1,024 episodes {p['mean_return']:,.1f} "
        f"+- {p['stderr']:.1f} (s.e.), {p['ended_early']} ended early; final minus 1,024 "
        f"{final - p['mean_return']:+,.1f}")
print(f"  final ({CHECKED}) minus 1,024 over the {len(final_minus)} runs: "
      f"{paired_interval(final_minus)}")

print()
print_tally(within, loaded_within, loaded_runs, gaps, len(CALLS), EARLIER)
held = [s for t, s in within if scored[s]["mean_return"] >= 6000]
print(f"of the {len(within)} within 120 s, {len(held)} hold 6,000 over 1,024 episodes (seeds "
      + ", ".join(map(str, held)) + ")")
