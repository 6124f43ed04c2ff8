"""The fifty-sixth GPU session's rows (BENCHMARKS.md, "Fifty-sixth GPU session"), from the raw
files here: `python docs/gpu-2026-12-25-s56/seeds.py` prints
- experiments/eval_programs.py's four runs (the thirty-sixth GPU session's LLP, seed index 1
  and 0, the default precision and `highest`): each repeat's check, row and check minus row, each
  run's mean difference and 95% t interval, the same init keys' checks and rows across two
  processes (how far a GPU rerun of one program moves them), and all default pairs pooled;
- seeds 50-55 (`--time-limit 125 --target-return 6000 --target-check 1000 --trace-cache`; 50
  cold, filling the cache, 51-55 loaded), their rows as the fifty-fifth session's script prints
  them;
- their check/row pairs, and those of the fifty-fourth and fifty-fifth sessions' runs (all
  pairs, and the fifty-fifth session's split at a row of 4,900);
then the tallies: how many knew 6,000 within 120 s, and the sessions' totals."""
import contextlib
import io
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir))
from docs.sessions import check_runs, print_tally, session  # noqa: E402
from hyperjax.figures import difference_ci  # noqa: E402

CALLS = {50: 3, 51: 3, 52: 3, 53: 4, 54: 4, 55: 5}
# single-seed runs of the preset before this session, and those within 120 s
EARLIER = (59, 16)
EVP = [("evp-default-1", "seed index 1, default, call 1"),
       ("evp-highest-1", "seed index 1, highest, call 1"),
       ("evp-default-0", "seed index 0, default, call 2"),
       ("evp-default12-1", "seed index 1, default, 12 repeats, call 2")]


def interval(diffs):
  d, lo, hi = difference_ci(diffs, [0.0] * len(diffs), paired=True)
  above, below = sum(x > 0 for x in diffs), sum(x < 0 for x in diffs)
  return (f"{len(diffs)} pairs, {above} above, {below} below, mean {d:+,.1f} [95% t {lo:+,.1f}, "
          f"{hi:+,.1f}]" + (" excludes 0" if lo > 0 or hi < 0 else " includes 0"))


runs = {}
for name, label in EVP:
  data = json.load(open(os.path.join(HERE, name + ".json")))
  (setting, rows), = data["rows"].items()
  runs[name] = rows
  print(f"{label} ({setting}; dots {data['dots'][setting]}):")
  for r in rows:
    print(f"  repeat {r['repeat']}: check {r['check']:,.1f} (s.e. {r['check_stderr']:.0f}), row "
          f"{r['row']:,.1f} (s.e. {r['row_stderr']:.0f}), {r['check'] - r['row']:+,.1f}; check "
          f"{r['check_s']:.2f} s, chunk {r['chunk_s']:.2f} s")
  print("  " + interval([r["check"] - r["row"] for r in rows]))
print("the same init keys 0-5 of seed index 1, default, in two processes (call 1, call 2):")
first, again = runs["evp-default-1"], runs["evp-default12-1"][:6]
print("  checks moved " + ", ".join(f"{abs(a['check'] - b['check']):.1f}"
                                    for a, b in zip(first, again))
      + "; rows moved " + ", ".join(f"{abs(a['row'] - b['row']):.1f}"
                                    for a, b in zip(first, again)))
print("  call 1's checks against the highest run's (init keys 0-3): "
      + ", ".join(f"{abs(a['check'] - b['check']):.1f}"
                  for a, b in zip(first, runs["evp-highest-1"])))
pooled = [r["check"] - r["row"] for n in ("evp-default-1", "evp-default-0", "evp-default12-1")
          for r in runs[n]]
print("all default pairs pooled (keys 0-5 of seed index 1 twice): " + interval(pooled))
print()

pairs = []   # (row, check minus row): this session's loop runs', then the two before
within, loaded_within, loaded_runs, gaps, diffs = check_runs(HERE, CALLS, pairs)
print()
print("these runs' check/row pairs: " + interval(diffs))
print("  of them rows of 4,900 and above: " + interval([d for r, d in pairs if r >= 4900]))
with contextlib.redirect_stdout(io.StringIO()):   # the two sessions before, unprinted
  s55 = session("gpu-2026-12-25-s55")   # (its script prints as it loads)
  check_runs(os.path.join(HERE, os.pardir, "gpu-2026-12-25-s55"), {**s55.COLD, **s55.CALLS}, pairs)
  check_runs(os.path.join(HERE, os.pardir, "gpu-2026-12-24-s54"), s55.S54_CALLS, pairs)
print("rows of 4,900 and above, the fifty-fourth to fifty-sixth sessions (the fifty-fifth's "
      "split, its 16 pairs and this session's): " + interval([d for r, d in pairs if r >= 4900]))
print("all pairs of the three sessions: " + interval([d for _, d in pairs]))

print()
print_tally(within, loaded_within, loaded_runs, gaps, len(CALLS), EARLIER)
