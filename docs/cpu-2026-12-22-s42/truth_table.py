"""The forty-second session's truth rows from `critic_gradients.py --truth-out` files.

  python docs/cpu-2026-12-22-s42/truth_table.py docs/cpu-2026-12-22-s42/truth-*.npz

One table per file: for each first action, the critics' gain over the LLP's action and the
rollouts' (mean +- standard error over the states, share above 0), and the rollouts' gain over
the states where neither that branch nor the LLP's fell within the horizon (in any noise draw:
few states are left with a noisy continuation).
"""
import sys

import numpy as np


def mean_se(x):
  if x.size < 2:
    return "-"
  return f"{x.mean():+.2f} +- {x.std(ddof=1) / np.sqrt(x.size):.2f}"


for path in sys.argv[1:]:
  d = np.load(path)
  names, q, r, steps = list(d["names"]), d["critics"], d["rollouts"], d["steps"]
  horizon = steps.max()
  print(f"\n{path}: {r.shape[1]} states; Q^LLP by rollout {r[0].mean():.1f}, critics "
        f"{q[0].mean():.1f}")
  print("| first action | critics' gain | rollouts' gain (share > 0) | without falls (states) |")
  print("|---|---|---|---|")
  rows = [(m, i) for i, m in enumerate(names) if i]
  for m, i in rows:
    gain, ok = r[i] - r[0], (steps[i] == horizon) & (steps[0] == horizon)
    crit = mean_se(q[i] - q[0]) if d["k"][i] <= 1 else "-"
    print(f"| {m} | {crit} | {mean_se(gain)} ({np.mean(gain > 0):.2f}) | "
          f"{mean_se(gain[ok])} ({ok.sum()}) |")
  i, j = names.index("along"), names.index("against")
  half = (r[i] - r[j]) / 2
  print(f"| (along - against) / 2 | {mean_se((q[i] - q[j]) / 2)} | {mean_se(half)} "
        f"({np.mean(half > 0):.2f}) | - |")
  print(f"| (along + against) / 2 | {mean_se((q[i] + q[j]) / 2 - q[0])} | "
        f"{mean_se((r[i] + r[j]) / 2 - r[0])} | - |")
