"""Replays `--target-check` on the committed single-seed runs of the `fast` preset (their
metrics.csv, in the GPU sessions' tarballs): when each would have known 6,000 with checks, against
when it did without. `python docs/target_check.py [D] [CHECK_S]` (default 1000 and 1.35).

A chunk's row scores the params of `eval_groups` (4) chunks before, so the params at the end of
the chunk that gives row i are those that row i + 4 scores. The replay takes row i + 4's value
as what a check after row i's chunk would have seen (a check runs the final evaluation's
program on the same params and initial states, whose floating-point path on the GPU differs
from the chunk's: an estimate, not a measurement), adds CHECK_S
(the final evaluation's 1.3-1.4 s on an H100 and an H200, 2026-12-24) for every check to every
later time, and stops a run after the first chunk past 125 s (the runs since the forty-third
GPU session had that limit; the forty-first's and forty-second's had none but a call's timeout). A check that would need a row
past the run's end counts as falling short."""
import csv
import glob
import io
import json
import os
import sys
import tarfile

DOCS = os.path.dirname(os.path.abspath(__file__))
TARGET, LIMIT_S = 6000.0, 125.0
# sessions whose runs already ran with --target-check (their rows stop at a check's 6,000) from
# before config.json recorded it ("stopping", since 53673bc): measured, so not replayed (their
# seeds.py prints them), nor is a run whose config.json records a check
CHECKED = ("gpu-2026-12-24-s54",)


def runs():
  """[(name, config, [(env_steps, eval_return, wall_s)] of the chunk rows)] of every committed
  single-seed pretraining tarball of the 16,384-env preset run without checks."""
  out = []
  for path in sorted(glob.glob(os.path.join(DOCS, "gpu-*", "*.tgz"))):
    if os.path.basename(os.path.dirname(path)) in CHECKED:
      continue
    with tarfile.open(path) as tar:
      names = tar.getnames()
      cfgs = [n for n in names if n.endswith("config.json")]
      csvs = [n for n in names if n.endswith("metrics.csv")]
      if len(cfgs) != 1 or len(csvs) != 1:
        continue
      meta = json.load(tar.extractfile(cfgs[0]))
      rows = list(csv.DictReader(io.TextIOWrapper(tar.extractfile(csvs[0]))))
    cfg = meta.get("config", meta)
    if (meta.get("stopping") or {}).get("target_check") is not None:
      continue
    if meta.get("kind") != "pretrain" or cfg.get("num_envs") != 16384 or {
        r["seed"] for r in rows} != {rows[0]["seed"]}:
      continue
    chunk_rows = [(int(r["env_steps"]), float(r["eval_return"]), float(r["wall_s"]))
                  for r in rows[:-1]]   # the last row is the final evaluation
    out.append((os.path.relpath(path, DOCS), cfg, chunk_rows))
  return out


def known(rows, margin=None, check_s=0.0, groups=4):
  """When the run knows TARGET (wall s, or None): without checks (``margin`` None) the first row
  at or above it; with them also the first check that reaches it."""
  cost = 0.0
  for i, (_, value, wall) in enumerate(rows):
    if value >= TARGET:
      return wall + cost
    if margin is not None and value >= TARGET - margin:
      cost += check_s
      if i + groups < len(rows) and rows[i + groups][1] >= TARGET:
        return wall + cost
    if wall + cost > LIMIT_S:   # after the chunk's target checks, as the runner does
      return None
  return None


if __name__ == "__main__":
  margin = float(sys.argv[1]) if len(sys.argv) > 1 else 1000.0
  check_s = float(sys.argv[2]) if len(sys.argv) > 2 else 1.35
  found = runs()
  within = {False: 0, True: 0}
  for name, cfg, rows in found:
    before, after = known(rows), known(rows, margin, check_s)
    for checked, t in ((False, before), (True, after)):
      within[checked] += t is not None and t <= 120.0
    fmt = lambda t: "      -" if t is None else f"{t:7.1f}"
    print(f"{name:42s} seed {cfg.get('seed', '?'):>2}  known 6,000 after {fmt(before)} s; with "
          f"--target-check {margin:g} {fmt(after)} s")
  print(f"{len(found)} runs: {within[False]} knew 6,000 within 120 s; with --target-check "
        f"{margin:g} (checks of {check_s:g} s) {within[True]} would have")
