"""What a smaller `--target-check` margin would have done to the loop's runs (BENCHMARKS.md,
"Fifty-ninth GPU session"), replayed from the logs of the fifty-fourth to fifty-ninth GPU
sessions: every single-seed run of the fast preset with `--target-check 1000`. With margin D a
check follows a row within D of 6,000; a margin below 1,000 checks a subset of the chunks the
runs checked, so its outcome is known from the logs: a skipped check that fell short saves its
seconds (1.58 s over 256 episodes, 1.40 over 16), a skipped check that reached 6,000 loses the
stop (the run goes on, into chunks the log does not show: counted as not within 120 s).
Margins up to a run's own replay exactly (a check reads the state and changes nothing else), so
a loop run with a wider margin answers for every narrower one.
`python docs/gpu-2026-12-25-s59/margins.py [FOLDER ...] [--margins 2000,1500,1000]` (folders
under docs/; by default the fifty-fourth to fifty-ninth sessions')."""
import argparse
import glob
import json
import os
import re
import sys
import tarfile

DOCS = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
sys.path.insert(0, os.path.join(DOCS, os.pardir))
from docs.sessions import CHECK, STOP  # noqa: E402   a short check's line; a check's stop

ROW = re.compile(r"chunk (\d+)/\d+ .*eval return \(at [\d.]+M\) ([\d.]+)")
BY_ROW = re.compile(r"reached: mean eval return [\d.]+ at [\d.]+M env steps, known after "
                    r"([\d.]+)s; stopping at")
TARGET = 6000.0
FOLDERS = ["gpu-2026-12-24-s54", "gpu-2026-12-25-s55", "gpu-2026-12-25-s56",
           "gpu-2026-12-25-s57", "gpu-2026-12-25-s58", "gpu-2026-12-25-s59"]


def run_margin(log_path):
  """The run's `--target-check` margin, from config.json in the .tgz beside its log (1,000 where
  the config predates its "stopping" entry: every such run of the loop used 1,000)."""
  tgz = log_path[:-len(".log")] + ".tgz"
  with tarfile.open(tgz) as tar:
    name = next(n for n in tar.getnames() if n.endswith("/config.json"))
    config = json.load(tar.extractfile(name))
  return float((config.get("stopping") or {}).get("target_check") or 1000.0)


def runs(folders=FOLDERS):
  """[(name, {chunk: row}, {chunk: check that fell short}, ("check", chunk, s) | ("row", s) |
  None, a check's seconds, the run's margin)] of the runs with target checks."""
  out = []
  for log_path in sorted(p for folder in folders
                         for p in glob.glob(os.path.join(DOCS, folder, "call*-pre-s*.log"))):
    with open(log_path) as f:
      log = f.read()
    if "target check" not in log and not STOP.search(log):
      continue   # no check was ever due (no row came within 1,000 of 6,000)
    rows = {int(k): float(v) for k, v in ROW.findall(log)}
    short = {int(k): float(v) for k, v, _ in CHECK.findall(log)}
    by_check, by_row = STOP.search(log), BY_ROW.search(log)
    stop = (("check", max(rows), float(by_check.group(3))) if by_check
            else ("row", float(by_row.group(1))) if by_row else None)
    cost = 1.58 if "over 256 episodes" in log else 1.40
    name = os.path.basename(os.path.dirname(log_path))[-3:] + "/" + os.path.basename(log_path)
    out.append((name, rows, short, stop, cost, run_margin(log_path)))
  return out


def replay(margin, all_runs):
  """(runs known within 120 s, stops lost, seconds saved per stopped run)."""
  within, lost, saved = 0, 0, []
  for name, rows, short, stop, cost, own in all_runs:
    if margin > own:
      raise ValueError(f"{name} ran with margin {own:,.0f}: a margin of {margin:,.0f} checks "
                       "chunks its log does not show")
    if stop is None:
      continue
    if stop[0] == "check" and rows[stop[1]] < TARGET - margin:
      lost += 1
      continue
    skipped = sum(rows[k] < TARGET - margin for k in short)
    saved.append(skipped * cost)
    within += stop[-1] - skipped * cost <= 120.0
  return within, lost, saved


if __name__ == "__main__":
  parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  parser.add_argument("folders", nargs="*", default=FOLDERS)
  parser.add_argument("--margins", default="1000,900,800,700,600,500,250,0")
  args = parser.parse_args()
  all_runs = runs(args.folders)
  stopped = sum(r[3] is not None for r in all_runs)
  own = sorted({r[5] for r in all_runs})
  print(f"{len(all_runs)} runs with target checks (margin " + ", ".join(f"{m:,.0f}" for m in own)
        + f"), {stopped} of them stopped at 6,000; {sum(len(r[2]) for r in all_runs)} checks fell "
        "short")
  for margin in (float(m) for m in args.margins.split(",")):
    within, lost, saved = replay(margin, all_runs)
    print(f"  margin {margin:5,.0f}: {within:2} within 120 s, {lost:2} stops lost, "
          f"{sum(saved) / len(saved):.2f} s saved per stopped run (at most {max(saved):.2f})")
