"""The forty-eighth GPU session's rows (BENCHMARKS.md, "Forty-eighth GPU session"), from the raw
files here: `python docs/gpu-2026-12-24-s48/seeds.py` prints
- each transfer run of calls 1 and 2 (no anchor, ten seeds, 2.06M env steps, -x and -y): its eval
  return at its start (16.4k env steps), at the first trained evaluation (144.4k), at 1.04M and at
  its end (2.06M), its lowest trained one and its final task velocity; per method, the mean of the
  20 runs at those points and how many of the runs that start above 2,500 end below their start
  (the forty-first session's seeds.py prints these rows);
- per method, how many runs end moving along their direction and how many gain from 1.04M to
  2.06M;
- per direction and method: the ten seeds' mean at 1.04M and at 2.06M, seeds 0-4 and 5-9 at
  2.06M, the forty-seventh session's ten seeds at 1.04M (their end; the same LLP, preset, options
  and seeds, both methods in one program) and the forty-third's five seeds at 2.06M (one method per
  program, as here; H100); then the HLP minus fine-tuning paired by seed, at 1.04M and at 2.06M
  [95% t interval, as `make figures` gives], for these ten seeds, for seeds 0-4 and 5-9, and for the
  forty-third session's five;
- the variant `full` of call 3 (2 seeds x 4 directions): its mean eval return at every evaluation,
  next to the forty-third session's Hadamard HLP (call 1) and the forty-seventh's depth 3 and
  mixture, for the same seeds at the same env steps; each run's final return and first chunk's
  training reward, critic loss and Q; and its env steps/s summed over the 8 runs."""
import os
import re
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DOCS = os.path.join(HERE, os.pardir)
sys.path.insert(0, os.path.join(DOCS, os.pardir))
from docs.sessions import direction_rows, ret, session  # noqa: E402, F401 (s50 uses s48.ret)

s41 = session("gpu-2026-12-22-s41")
rows = session("gpu-2026-12-24-s47").rows   # a tarball's runs, read as `make figures` reads them
MID, END = s41.POINTS["1.04M"], s41.POINTS["last"]
CALLS = ["call1-tr-goal-hlp.tgz", "call2-tr-goal-finetune.tgz"]


def transfer_summary(here, calls, s47_tgz, directions):
  """Prints the rows of the transfer runs in ``calls`` (ten seeds of each method, 2.06M env steps)
  next to the forty-seventh session's ten seeds at 1.04M (``s47_tgz``) and the forty-third's five
  at 2.06M, per direction; returns the forty-third's runs (the fiftieth session's seeds.py calls
  this for +x and +y)."""
  s41.transfer_rows(here, calls)
  now = {k: v for tgz in calls for k, v in rows(here, tgz).items()}
  for method in ("hlp", "finetune"):
    mine = {k: rs for k, rs in now.items() if k[0] == method}
    along = sum(float(rs[END]["eval_task_velocity"]) > 0 for rs in mine.values())
    gain = sum(float(rs[END]["eval_return"]) > float(rs[MID]["eval_return"])
               for rs in mine.values())
    print(f"{method}: {along} of {len(mine)} runs end moving along their direction; {gain} gain "
          "from 1.04M to 2.06M")
  print()

  s47 = rows(os.path.join(DOCS, "gpu-2026-12-24-s47"), s47_tgz)
  s43 = os.path.join(DOCS, "gpu-2026-12-22-s43")
  s43 = {k: v for tgz in CALLS for k, v in rows(s43, tgz).items()}   # the same file names
  ten, low = range(10), range(5)
  for direction in directions:
    direction_rows(now, direction, MID, END,
                   [("the forty-seventh session's ten at 1.04M", s47, ten, MID),
                    ("the forty-third's five at 2.06M", s43, low, END)],
                   [("ten seeds", now, ten, (MID, END)), ("seeds 0-4", now, low, (MID, END)),
                    ("seeds 5-9", now, range(5, 10), (MID, END)),
                    ("forty-third, 0-4", s43, low, (MID, END))])
  print()
  return s43


if __name__ == "__main__":   # the fiftieth session's seeds.py imports transfer_summary()
  s43 = transfer_summary(HERE, CALLS, "call1-tr-goal-mx-my.tgz", ("-x", "-y"))
  variants = rows(HERE, "call3-variants.tgz")
  runs = {k: rs for k, rs in variants.items() if k[0] == "hlp-full"}
  seeds = sorted({s for (_, _, s) in runs})
  points = sorted(set.intersection(*(set(rs) for rs in runs.values())))
  s47_var = rows(os.path.join(DOCS, "gpu-2026-12-24-s47"), "call3-variants.tgz")
  others = [("Hadamard", {k: rs for k, rs in s43.items() if k[0] == "hlp" and k[2] in seeds})]
  others += [(m, {k: rs for k, rs in s47_var.items() if k[0] == m}) for m in ("hlp-depth3",
                                                                            "mixture")]

  def mean_at(r, s):
    v = [float(rs[s]["eval_return"]) for rs in r.values() if s in rs]
    return f"{statistics.mean(v):7,.0f}" if len(v) == len(runs) else "      -"

  print(f"variant full ({len(runs)} runs, seeds {seeds}; full / "
        + " / ".join(name for name, _ in others) + "):")
  for s in points:
    print(f"  {s / 1000:6.1f}k {mean_at(runs, s)} / "
          + " / ".join(mean_at(r, s) for _, r in others))
  for (_, direction, seed), rs in sorted(runs.items()):
    first = rs[points[0]]
    print(f"  {direction} seed {seed}: final {float(rs[points[-1]]['eval_return']):7,.1f}; first "
          f"chunk training reward {float(first['train_reward']):+.2f}, critic loss "
          f"{float(first['critic_loss']):.1f}, Q {float(first['q']):+.1f}")
  log = open(os.path.join(HERE, "call3-var-full.log")).read()
  done = float(re.search(r"done in ([\d.]+)s", log).group(1))
  compiled = re.search(r"together in ([\d.]+)s", log).group(1)
  print(f"  compile {compiled} s; training {done} s, "
        f"{len(runs) * points[-1] / done / 1e3:.1f}k env steps/s summed over the runs (the final "
        "evaluation's time included)")
