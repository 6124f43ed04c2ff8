"""Loads a GPU session's seeds.py (docs/gpu-*/seeds.py) as a module, for a later session's script
to reuse its readers and rows (a script's printing runs only when it is run itself); and the
rows that several sessions' scripts print: a pretraining run's, and a transfer comparison's per
direction."""
import csv
import importlib.util
import io
import json
import os
import re
import statistics
import tarfile

DOCS = os.path.dirname(os.path.abspath(__file__))


def session(folder):
  """docs/<folder>/seeds.py as a module."""
  spec = importlib.util.spec_from_file_location(
      folder.replace("-", "_"), os.path.join(DOCS, folder, "seeds.py"))
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


def evaluated(here, name):
  """The scored policies of a `hyperjax evaluate --json` file, docs/<session>/<name>.json."""
  with open(os.path.join(here, name + ".json")) as f:
    return json.load(f)["policies"]


def paired_interval(diffs):
  """The mean of ``diffs`` and its 95% t interval, "+1.0 [95% t -2.0, +4.0]" (the fifty-seventh
  and later sessions' scripts print these)."""
  from hyperjax.figures import difference_ci
  d, lo, hi = difference_ci(diffs, [0.0] * len(diffs), paired=True)
  return f"{d:+,.1f} [95% t {lo:+,.1f}, {hi:+,.1f}]"


def run_log(here, call, seed):
  """The console log of pretraining run ``seed`` of call ``call``: docs/<session>/call<call>-pre-
  s<seed>.log."""
  with open(os.path.join(here, f"call{call}-pre-s{seed}.log")) as f:
    return f.read()


def final_return(log):
  """A pretraining log's final eval return."""
  return float(re.search(r"final eval return ([\d.]+)", log).group(1))


def chunk_evals(log):
  """A pretraining log's chunk evaluations in order: [(eval return, "at" env steps as printed)]."""
  return [(float(v), at) for at, v in re.findall(r"eval return \(at ([\d.]+[kM])\) ([\d.]+)", log)]


def first_above(log, levels=(2000, 4000, 5000)):
  """Where a pretraining log's chunk evaluations first pass each of ``levels``, as the fifty-first
  and fifty-second sessions' scripts print it ("2,000 at 20.69M, ..., 5,000 at none")."""
  evals = chunk_evals(log)
  return ", ".join(f"{level:,} at " + next((at for r, at in evals if r > level), "none")
                   for level in levels)


def pretrain_line(log, seed):
  """One pretraining run's row, from its log's text: compile, whether 6,000 was reached, the best
  chunk evaluation, where it stopped and why (its time limit, or 6,000 known after so many
  seconds, from a row or from a target check) and its final evaluation (the forty-third to
  fifty-fourth sessions' scripts print these)."""
  compiled = re.search(r"programs compiled in ([\d.]+)s", log).group(1)
  evals = chunk_evals(log)
  final = re.search(r"done in ([\d.]+)s: final eval return ([\d.]+)", log)
  stop = re.search(r"after chunk (\d+): stopping at ([\d.]+M)", log)
  known = re.search(r"mean eval return [\d.]+ at ([\d.]+M) env steps(?: \(the params at the "
                    r"chunk's end, checked at once\))?, known after ([\d.]+)s; "
                    r"stopping (?:at ([\d.]+M)|there)", log)
  best = max(evals)
  return (f"pretrain seed {seed}: compile {compiled} s; "
          + ("6,000 reached" if max(best[0], float(final.group(2))) >= 6000 else "no 6,000")
          + f"; best chunk evaluation {best[0]:,.1f} (at {best[1]}); "
          + (f"time limit after chunk {stop.group(1)} ({stop.group(2)})" if stop
             else f"6,000 known after {known.group(2)} s (at {known.group(1)}), stopped at "
             f"{known.group(3)}" if known and known.group(3)
             else f"6,000 known after {known.group(2)} s by a target check (at {known.group(1)}), "
             "stopped there" if known else "ran all its env steps")
          + f"; final eval return {float(final.group(2)):,.1f}, done in {final.group(1)} s")


CHECK = re.compile(r"target check after chunk (\d+): mean eval return ([\d.]+) at ([\d.]+M) env "
                   r"steps, below")
STOP = re.compile(r"target return 6000 reached: mean eval return ([\d.]+) at ([\d.]+M) env steps "
                  r"\(the params at the chunk's end, checked at once\), known after ([\d.]+)s")
KNOWN = re.compile(r"target return 6000 reached: mean eval return [\d.]+ at [\d.]+M env steps.*, "
                   r"known after ([\d.]+)s")


def check_metrics(here, call, seed):
  """A pretraining run's metrics.csv in docs/<session>/call<call>-pre-s<seed>.tgz: the chunk rows'
  wall_s, the final row's, and {env_steps: eval_return_stderr} of the chunk rows."""
  with tarfile.open(os.path.join(here, f"call{call}-pre-s{seed}.tgz")) as tar:
    rows = list(csv.DictReader(io.TextIOWrapper(tar.extractfile(f"pre-s{seed}/metrics.csv"))))
  stderr = {int(r["env_steps"]): float(r["eval_return_stderr"]) for r in rows[:-1]}
  return [float(r["wall_s"]) for r in rows[:-1]], float(rows[-1]["wall_s"]), stderr


def check_runs(here, calls, pairs=None):
  """Prints, for each single-seed pretraining run with target checks in ``here`` ({seed: call}:
  docs/<session>/call<call>-pre-s<seed>.log and .tgz), its row (``pretrain_line``), where its
  chunks' eval return first passes 2,000, 4,000 and 5,000, its target checks (each check's mean
  eval return, and where the row that scores the same params four chunks later came before the
  run stopped, that row's return and the check minus it in the row's standard errors; the
  seconds the stopping check took and the seconds the short checks added; where a check stopped
  the run, when the row scoring the same params would have come without checks: four median
  steps later, less the checks' seconds, an estimate) and its env steps/s at its last five chunks
  (the fifty-fourth and fifty-fifth GPU sessions' scripts print these). Returns
  (within: [(seconds, seed)] of the runs that knew 6,000 within 120 s, by a check or a row, how
  many of those were loaded from the trace cache, how many runs were, the stopping checks'
  seconds, the check minus row differences). ``pairs``: a list to append (row, check minus row)
  to."""
  within, loaded_within, loaded_runs, gaps, diffs = [], 0, 0, [], []
  for seed, call in calls.items():
    log = run_log(here, call, seed)
    print(pretrain_line(log, seed))
    print("  chunks' eval return first above " + first_above(log))
    rows = dict((at, v) for v, at in chunk_evals(log))
    checks = [(int(k), float(v), at) for k, v, at in CHECK.findall(log)]
    stop = STOP.search(log)
    chunk_walls, final_wall, stderr = check_metrics(here, call, seed)
    cells = []
    for _, value, at in checks:
      later = rows.get(at)
      se = next((e for n, e in stderr.items() if f"{n / 1e6:.2f}M" == at), None)
      cells.append(f"{value:,.1f} at {at}" + (f" (row {later:,.1f}, {value - later:+,.1f}, "
                                               f"{(value - later) / se:+.1f} s.e.)"
                                               if later is not None else " (no row)"))
      if later is not None:
        diffs.append(value - later)
        if pairs is not None:
          pairs.append((later, value - later))
    if stop:
      cells.append(f"{float(stop.group(1)):,.1f} at {stop.group(2)} reached 6,000")
    # row j comes with chunk j + 4 (it scores chunk j's params), so a check after chunk k falls
    # between rows k - 4 and k - 3; the first step is left out (it holds no check: from chunk 4 on)
    steps = {j: b - a for j, (a, b) in enumerate(zip(chunk_walls, chunk_walls[1:])) if j > 0}
    after = {k - 4 for k, _, _ in checks}
    plain = [s for j, s in steps.items() if j not in after]
    extra = [steps[j] - statistics.median(plain) for j in sorted(after) if j in steps and plain]
    last = f"; the stopping check {final_wall - chunk_walls[-1]:.2f} s" if stop else ""
    if stop:   # the row scoring the stopping check's params would have come four chunks later
      rowless = (float(stop.group(3)) - (len(checks) + 1) * statistics.median(extra or [1.43])
                 + 4 * statistics.median(plain))
      last += f"; without checks its row would have come at ~{rowless:.1f} s"
    print(f"  {len(checks) + bool(stop)} target check(s): " + ("; ".join(cells) or "none")
          + (f"; the short ones added {', '.join(f'{e:+.2f}' for e in extra)} s" if extra else "")
          + last)
    rates = [int(r) for r in re.findall(r"(\d+)k steps/s", log)][-5:]
    print(f"  {min(rates):,}-{max(rates):,}k env steps/s at its last five chunks")
    if stop:
      gaps.append(final_wall - chunk_walls[-1])
    cached = "loaded from the trace cache" in log
    loaded_runs += cached
    known = KNOWN.search(log)   # a check's stop or a row's
    if known and float(known.group(1)) <= 120.0:
      within.append((float(known.group(1)), seed))
      loaded_within += cached
  return within, loaded_within, loaded_runs, gaps, diffs


def ret(runs, method, direction, seeds, steps):
  """Eval returns at ``steps`` of one method and direction, in seed order, from
  {(method, direction, seed): {env_steps: metrics row}}."""
  return [float(runs[(method, direction, s)][steps]["eval_return"]) for s in seeds]


def direction_rows(now, direction, mid, end, earlier, pairs):
  """A direction's rows of ten seeds of the HLP and fine-tuning (``now``) at 1.04M (``mid``) and
  2.06M (``end``) env steps: per method, the means of the ten seeds at both and of seeds 0-4 and
  5-9 at the end, then each of ``earlier`` ((label, runs, seeds, steps): another batch's mean);
  then for each of ``pairs`` ((name, runs, seeds, points)), the HLP minus fine-tuning paired by
  seed at each of ``points`` [95% t interval, as `make figures` gives] (the forty-eighth and
  fifty-first sessions' scripts print these)."""
  from hyperjax.figures import difference_ci
  ten, low, high = range(10), range(5), range(5, 10)
  for method in ("hlp", "finetune"):
    def mean(runs, seeds, steps):
      return f"{statistics.mean(ret(runs, method, direction, seeds, steps)):7,.0f}"
    print(f"{direction} {method:8s}: ten seeds at 1.04M {mean(now, ten, mid)}, at 2.06M "
          f"{mean(now, ten, end)} (seeds 0-4 {mean(now, low, end)}, 5-9 {mean(now, high, end)})"
          + "".join(f"; {label} {mean(runs, seeds, steps)}"
                    for label, runs, seeds, steps in earlier))
  for name, runs, seeds, points in pairs:
    cells = []
    for steps in points:
      d, lo, hi = difference_ci(ret(runs, "hlp", direction, seeds, steps),
                                ret(runs, "finetune", direction, seeds, steps), paired=True)
      cells.append(f"at {'1.04M' if steps == mid else '2.06M'} {d:+7,.0f} [{lo:+,.0f}, {hi:+,.0f}]"
                   + (" separates" if lo > 0 or hi < 0 else ""))
    print(f"  hlp - finetune, paired, {name:16s}: " + "; ".join(cells))


def method_rows(folder, *tgzs):
  """{(method, direction, seed): {env_steps: row}} of the tarballs in docs/<folder>, read as
  `make figures` reads them, the method named without its anchor ("hlp-anchor0.4" is "hlp")."""
  s47 = session("gpu-2026-12-24-s47")
  return {(m.split("-anchor")[0], d, s): rs for tgz in tgzs
          for (m, d, s), rs in s47.rows(os.path.join(DOCS, folder), tgz).items()}


def anchored_ten_seeds(folder, calls, directions, unanchored):
  """The rows of one session's two calls of ten anchored seeds at 2.06M env steps in two
  directions (``calls``: the HLP's and fine-tuning's tarballs in docs/<folder>), as the
  fifty-first and fifty-third sessions' scripts print them: every run (the forty-first session's
  rows), runs along their direction and gains from 1.04M to 2.06M, per direction
  ``direction_rows`` against the forty-fifth session's ten seeds at 1.04M and the forty-first's
  five at 2.06M, the finals below the zero-shot LLP and the methods' correlation, and each
  method's finals minus ``unanchored`` ((label, folder, tgzs): the same seeds unanchored), paired
  by seed. Returns the runs ({(method, direction, seed): {env_steps: row}})."""
  from hyperjax.figures import difference_ci
  s41 = session("gpu-2026-12-22-s41")
  mid, end = s41.POINTS["1.04M"], s41.POINTS["last"]
  methods = ("hlp", "finetune")
  s41.transfer_rows(os.path.join(DOCS, folder), calls)
  now = method_rows(folder, *calls)
  for method in methods:
    mine = [rs for k, rs in now.items() if k[0] == method]
    along = sum(float(rs[end]["eval_task_velocity"]) > 0 for rs in mine)
    gain = sum(float(rs[end]["eval_return"]) > float(rs[mid]["eval_return"]) for rs in mine)
    print(f"{method}: {along} of {len(mine)} runs end moving along their direction; {gain} gain "
          "from 1.04M to 2.06M")
  print()

  s45 = method_rows("gpu-2026-12-24-s45", "call1-tr-hlp.tgz", "call2-tr-finetune.tgz")
  s41_runs = method_rows("gpu-2026-12-22-s41", "call1-tr-goal-hlp.tgz", "call2-tr-goal-finetune.tgz")
  zeroshot = method_rows("gpu-2026-12-21-s36", "call4-tr-zeroshot.tgz")
  ten, low, high = range(10), range(5), range(5, 10)
  for direction in directions:
    direction_rows(now, direction, mid, end,
                   [("the forty-fifth session's ten at 1.04M", s45, ten, mid),
                    ("the forty-first's five at 2.06M", s41_runs, low, end)],
                   [("ten seeds", now, ten, (mid, end)), ("seeds 0-4", now, low, (mid, end)),
                    ("seeds 5-9", now, high, (mid, end)), ("forty-fifth, ten", s45, ten, (mid,)),
                    ("forty-first, 0-4", s41_runs, low, (mid, end))])
    shot = statistics.mean(float(rs[min(rs)]["eval_return"]) for (_, d, _), rs in zeroshot.items()
                           if d == direction)
    finals = {m: ret(now, m, direction, ten, end) for m in methods}
    below = {m: sum(f < shot for f in v) for m, v in finals.items()}
    above = sum(h > f for h, f in zip(finals["hlp"], finals["finetune"]))
    print(f"  zero-shot LLP {shot:,.0f}; finals below it: hlp {below['hlp']} of 10, finetune "
          f"{below['finetune']} of 10; the HLP ends above fine-tuning on {above} of 10 seeds; the "
          f"finals correlate {statistics.correlation(finals['hlp'], finals['finetune']):+.2f}")
  print()

  label, other_folder, other_tgzs = unanchored
  other = method_rows(other_folder, *other_tgzs)
  for direction in directions:
    for method in methods:
      d, lo, hi = difference_ci(ret(now, method, direction, ten, end),
                                ret(other, method, direction, ten, end), paired=True)
      print(f"{direction} {method:8s}: weight 0.4 minus {label} unanchored runs, "
            f"paired by seed, at 2.06M {d:+7,.0f} [{lo:+,.0f}, {hi:+,.0f}]"
            + (" separates" if lo > 0 or hi < 0 else ""))
  print()
  return now


def print_check_rows(here, calls, checked):
  """``check_runs``'s rows, then the checks minus the rows scoring the same params (checks over
  ``checked`` episodes) and the runs that passed 6,000 during training, as the fifty-ninth and
  later sessions' scripts print them. Returns ``check_runs``'s outputs but the differences."""
  within, loaded_within, loaded_runs, gaps, diffs = check_runs(here, calls)
  if diffs:
    print(f"a {checked}-episode check minus the 16-episode row scoring the same params, "
          f"{len(diffs)} pairs: {paired_interval(diffs)}; {sum(d > 0 for d in diffs)} above")
  passed = [s for s, c in calls.items()
            if "; 6,000 reached;" in pretrain_line(run_log(here, c, s), s)]
  print(f"{len(passed)} of {len(calls)} passed 6,000 during training (seeds "
        + ", ".join(map(str, passed)) + ")")
  return within, loaded_within, loaded_runs, gaps


def print_tally(within, loaded_within, loaded_runs, gaps, runs, earlier):
  """The loop's tally as the fifty-sixth and later sessions' scripts print it: ``check_runs``'s
  outputs, this session's number of runs, and ``earlier`` = (single-seed runs of the preset
  before this session, those within 120 s)."""
  print(f"{len(within)} of {runs} runs knew 6,000 within 120 s (seeds "
        + ", ".join(f"{s} after {t} s" for t, s in sorted(within)) + f"); {loaded_within} of the "
        f"{loaded_runs} loaded from the trace cache")
  print(f"stopping checks {min(gaps):.2f}-{max(gaps):.2f} s")
  print(f"all sessions' single-seed runs of the preset: {earlier[1] + len(within)} of "
        f"{earlier[0] + runs} within 120 s")
