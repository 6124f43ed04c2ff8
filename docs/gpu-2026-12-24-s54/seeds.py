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
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import check_runs  # noqa: E402

CALLS = {26: 1, 27: 1, 28: 1, 29: 2, 30: 2, 31: 2, 32: 3, 33: 3, 34: 3, 35: 4, 36: 4, 37: 5}
EARLIER = (35, 5)   # single-seed runs of the preset before this session, and those within 120 s

within, loaded_within, loaded_runs, gaps, diffs = check_runs(HERE, CALLS)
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
