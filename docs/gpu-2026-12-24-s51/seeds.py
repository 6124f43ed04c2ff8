"""The fifty-first GPU session's rows (BENCHMARKS.md, "Fifty-first GPU session"), from the raw
files here: `python docs/gpu-2026-12-24-s51/seeds.py` prints
- each transfer run of calls 1 and 2 (actor anchor 0.4, ten seeds, 2.06M env steps, -x and -y)
  and each method's means (the forty-first session's seeds.py prints these rows), how many of a
  method's runs end moving along their direction and how many gain from 1.04M to 2.06M;
- per direction and method: the ten seeds' mean at 1.04M and at 2.06M, seeds 0-4 and 5-9 at
  2.06M, next to the forty-fifth session's ten seeds at 1.04M (the same LLP, preset, weight and
  seeds; their end) and the forty-first's five at 2.06M (the same, seeds 0-4; H100); then the HLP
  minus fine-tuning paired by seed, at 1.04M and at 2.06M [95% t interval, as `make figures`
  gives], for these ten seeds, seeds 0-4 and 5-9, the forty-fifth's ten and the forty-first's five;
- per direction: how many finals of each method end below the zero-shot LLP's return there (the
  thirty-sixth session's evaluation), on how many seeds the HLP ends above fine-tuning, and how
  the two methods' finals correlate over the seeds;
- per direction and method, these finals minus the forty-eighth session's unanchored runs of the
  same seeds (the same LLP, preset and env steps), paired by seed [95% t interval];
- each pretraining run of calls 3-5 (seeds 14-18): its row as the forty-third to fiftieth
  sessions' scripts print it, and the env steps at which its chunks' eval return first passes
  2,000, 4,000 and 5,000."""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DOCS = os.path.join(HERE, os.pardir)
sys.path.insert(0, os.path.join(DOCS, os.pardir))
from docs.sessions import anchored_ten_seeds, first_above, pretrain_line  # noqa: E402

anchored_ten_seeds("gpu-2026-12-24-s51", ["call1-tr-hlp-mx-my.tgz", "call2-tr-ft-mx-my.tgz"],
                   ("-x", "-y"), ("the forty-eighth session's", "gpu-2026-12-24-s48",
                                  ["call1-tr-goal-hlp.tgz", "call2-tr-goal-finetune.tgz"]))

for call, seed in ((3, 14), (3, 15), (4, 16), (4, 17), (5, 18)):
  log = open(os.path.join(HERE, f"call{call}-pre-s{seed}.log")).read()
  print(pretrain_line(log, seed))
  print("  chunks' eval return first above " + first_above(log))
