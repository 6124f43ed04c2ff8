"""The fifty-fifth GPU session's rows (BENCHMARKS.md, "Fifty-fifth GPU session"), from the raw
files here: `python docs/gpu-2026-12-25-s55/seeds.py` prints
- seed 38 (cold, `--target-return 100000 --target-check 100000 --time-limit 250`: a target check
  after every chunk from the fourth, none stopping the run), its rows as `check_runs` in
  docs/sessions.py prints them, then its check/row pairs (a check and the row that scores the
  same params four chunks later): how many above, below, the mean difference and its 95% t
  interval, with the fifty-fourth session's five pairs and this session's loaded runs' pairs,
  and split at a row of 4,900 (a split chosen after seeing the pairs);
  the seconds each of its checks added; when its first check above 6,000 came;
- seeds 39-49 (`--time-limit 125 --target-return 6000 --target-check 1000 --trace-cache`,
  loaded), their rows as the fifty-fourth session's script prints them;
then the tallies: how many knew 6,000 within 120 s, how many passed 6,000 during training, and
the sessions' totals."""
import contextlib
import io
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import CHECK, KNOWN, check_metrics, check_runs, chunk_evals  # noqa: E402
from hyperjax.figures import difference_ci  # noqa: E402

COLD = {38: 1}
CALLS = {39: 1, 40: 2, 41: 2, 42: 2, 43: 3, 44: 3, 45: 3, 46: 4, 47: 4, 48: 4, 49: 5}
S54_CALLS = {26: 1, 27: 1, 28: 1, 29: 2, 30: 2, 31: 2, 32: 3, 33: 3, 34: 3, 35: 4, 36: 4, 37: 5}
# single-seed runs of the preset before this session, those within 120 s, those passing 6,000
EARLIER = (47, 10, 17)


def pairs_line(label, diffs):
  """A line on check minus row differences: signs, the sign test, the mean's 95% t interval."""
  from scipy.stats import binomtest
  d, lo, hi = difference_ci(diffs, [0.0] * len(diffs), paired=True)
  above, below = sum(x > 0 for x in diffs), sum(x < 0 for x in diffs)
  return (f"{label}: {len(diffs)} pairs, {above} above, {below} below (sign test p "
          f"{binomtest(above, above + below).pvalue:.2g}); {min(diffs):+,.1f} to "
          f"{max(diffs):+,.1f}, mean {d:+,.1f} [95% t {lo:+,.1f}, {hi:+,.1f}]"
          + (" excludes 0" if lo > 0 or hi < 0 else " includes 0"))


def passed_in_training(log):
  """Whether a run passed 6,000 at a chunk row or a target check (not only at its final
  evaluation, which `pretrain_line`'s "6,000 reached" counts too)."""
  return (max(v for v, _ in chunk_evals(log)) >= 6000 or KNOWN.search(log) is not None
          or any(float(v) >= 6000 for _, v, _ in CHECK.findall(log)))


pairs = []   # (row, check minus row) of every pair of both sessions
_, _, _, _, cold_diffs = check_runs(HERE, COLD, pairs)
log = open(os.path.join(HERE, "call1-pre-s38.log")).read()
walls, _, _ = check_metrics(HERE, 1, 38)
checks = [(int(k), float(v)) for k, v, _ in CHECK.findall(log)]
# row i is written with chunk i + 4; a check after chunk k runs after row k - 4's chunk
steps = [b - a for a, b in zip(walls, walls[1:])]
print(f"  its chunk steps with a check {min(steps[1:]):.2f}-{max(steps[1:]):.2f} s (median "
      f"{statistics.median(steps[1:]):.2f}; the loaded runs' without checks below)")
k, value = next((k, v) for k, v in checks if v >= 6000)
print(f"  its first check above 6,000: after chunk {k} ({value:,.1f}), at ~"
      f"{walls[k - 4] + 1.44:.1f} s of its wall clock (the wall_s of the row written with chunk "
      f"{k}, {walls[k - 4]:.1f} s, plus a check's ~1.44 s)")
print()
within, loaded_within, loaded_runs, gaps, diffs = check_runs(HERE, CALLS, pairs)
print()
with contextlib.redirect_stdout(io.StringIO()):   # the fifty-fourth session's pairs, unprinted
  s54 = check_runs(os.path.join(HERE, os.pardir, "gpu-2026-12-24-s54"), S54_CALLS, pairs)[4]
print(pairs_line("seed 38, a check after every chunk", cold_diffs))
print(pairs_line("seeds 39-49 (loaded, checks within 1,000 of 6,000)", diffs))
print(pairs_line("the fifty-fourth session's seeds 26-37", s54))
print(pairs_line("all three", cold_diffs + diffs + s54))
# Split where the pairs part (chosen after seeing them, so a sign test's p overstates it): the
# rows of 4,900 and above, the window where the loaded runs' checks ran, and those below.
print(pairs_line("rows of 4,900 and above, all three", [d for r, d in pairs if r >= 4900]))
print(pairs_line("rows of 4,900 and above, seed 38's", [d for r, d in pairs[:len(cold_diffs)]
                                                        if r >= 4900]))
print(pairs_line("rows below 4,900 (seed 38's only)", [d for r, d in pairs if r < 4900]))
print()


passed = [s for s, c in {**COLD, **CALLS}.items()
          if passed_in_training(open(os.path.join(HERE, f"call{c}-pre-s{s}.log")).read())]
print(f"{len(within)} of {len(CALLS)} loaded runs knew 6,000 within 120 s (seeds "
      + ", ".join(f"{s} after {t} s" for t, s in sorted(within)) + f"); {loaded_within} of the "
      f"{loaded_runs} loaded from the trace cache; seed 38 (cold, never stopping) not within: its "
      "first check above 6,000 is above")
print(f"stopping checks {min(gaps):.2f}-{max(gaps):.2f} s; {len(passed)} of "
      f"{len(COLD) + len(CALLS)} passed 6,000 during training, at a row or a check (seeds "
      f"{', '.join(map(str, passed))})")
print(f"all sessions' single-seed runs of the preset: {EARLIER[1] + len(within)} of "
      f"{EARLIER[0] + len(COLD) + len(CALLS)} within 120 s; {EARLIER[2] + len(passed)} passed "
      "6,000 during training")
