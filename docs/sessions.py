"""Loads a GPU session's seeds.py (docs/gpu-*/seeds.py) as a module, for a later session's script
to reuse its readers and rows (a script's printing runs only when it is run itself); and the
row of a pretraining run that several sessions' scripts print."""
import importlib.util
import os
import re

DOCS = os.path.dirname(os.path.abspath(__file__))


def session(folder):
  """docs/<folder>/seeds.py as a module."""
  spec = importlib.util.spec_from_file_location(
      folder.replace("-", "_"), os.path.join(DOCS, folder, "seeds.py"))
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


def pretrain_line(log, seed):
  """One pretraining run's row, from its log's text: compile, whether 6,000 was reached, the best
  chunk evaluation, where it stopped and why (its time limit, or 6,000 known after so many
  seconds) and its final evaluation (the forty-third to fifty-first sessions' scripts print these)."""
  compiled = re.search(r"programs compiled in ([\d.]+)s", log).group(1)
  evals = [(float(v), at) for at, v in re.findall(r"eval return \(at ([\d.]+[kM])\) ([\d.]+)", log)]
  final = re.search(r"done in ([\d.]+)s: final eval return ([\d.]+)", log)
  stop = re.search(r"after chunk (\d+): stopping at ([\d.]+M)", log)
  known = re.search(r"mean eval return [\d.]+ at ([\d.]+M) env steps, known after ([\d.]+)s; "
                    r"stopping at ([\d.]+M)", log)
  best = max(evals)
  return (f"pretrain seed {seed}: compile {compiled} s; "
          + ("6,000 reached" if max(best[0], float(final.group(2))) >= 6000 else "no 6,000")
          + f"; best chunk evaluation {best[0]:,.1f} (at {best[1]}); "
          + (f"time limit after chunk {stop.group(1)} ({stop.group(2)})" if stop
             else f"6,000 known after {known.group(2)} s (at {known.group(1)}), stopped at "
             f"{known.group(3)}" if known else "ran all its env steps")
          + f"; final eval return {float(final.group(2)):,.1f}, done in {final.group(1)} s")
