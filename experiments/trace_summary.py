"""Where a traced program's device time goes, by the trainer's named scopes: a profile summary.

Reads the ``perfetto_trace.json.gz`` that ``jax.profiler.trace(dir, create_perfetto_trace=True)``
writes (``compile_probe.py --trace DIR`` makes one of a pretraining chunk) and, to name each
kernel's scope, the compiled program's HLO text (``DIR/chunk.hlo.txt``): every kernel event
carries its HLO instruction (``hlo_op``), and the instruction's ``op_name`` metadata holds the
``jax.named_scope`` path (``learn/sample``, ``critic_grad``, ``env_step`` ...).

  python experiments/trace_summary.py runs/trace            # prints the table, writes summary.json
  python experiments/trace_summary.py runs/trace --hlo-only # kernels per loop body, from the HLO

On a GPU the kernels are the events of the ``/device:GPU:N`` processes (one thread per stream);
on the CPU (tests) they are the XLA thunks that carry an ``hlo_op``. Reported: the span from
the first kernel's start to the last one's end, the time at least one kernel ran (busy) and the
idle rest (launch gaps and waits), kernel counts, and per scope: kernels, time and share of the
busy time, each also per iteration when ``--iterations`` is given. A kernel whose instruction
names no scope (XLA's passes drop some op_name metadata) counts in the scope of the kernel that
ran before it.
"""

from __future__ import annotations

import argparse
import glob
import gzip
import json
import os
import re
import sys
from collections import defaultdict

# The named scopes of hyperjax.train / hyperjax.ddpg, innermost wins (a scope path lists outer
# scopes first). "learn" holds whatever of the updates no inner scope names.
SCOPES = ("act", "env_step", "buffer_write", "learn", "sample", "critic_grad", "critic_adam",
          "actor_grad", "actor_adam", "polyak")
CONTAINERS = ("while", "call", "conditional")   # CPU thunks that hold other thunks


def find_trace(path: str) -> str:
  """The newest perfetto trace under ``path`` (a file, or a ``jax.profiler.trace`` directory)."""
  if os.path.isfile(path):
    return path
  found = sorted(glob.glob(os.path.join(path, "**", "perfetto_trace.json.gz"), recursive=True),
                 key=os.path.getmtime)
  if not found:
    raise FileNotFoundError(f"no perfetto_trace.json.gz under {path}")
  return found[-1]


def op_names(hlo_text: str) -> dict[str, str]:
  """``{instruction name: op_name metadata}`` of every instruction in an HLO module's text. A
  fusion without an op_name of its own (XLA's passes drop some) gets the most specific scope
  found among the instructions of the computation it calls (the latest in ``SCOPES``, which
  lists inner scopes after the outer ones)."""
  names, calls, bodies = {}, {}, {}
  for computation, lines in _computations(hlo_text).items():
    for line in lines:
      m = re.match(r"\s*(?:ROOT )?%([\w.\-]+) = ", line)
      if not m:
        continue
      op = re.search(r'op_name="([^"]*)"', line)
      if op:
        names[m.group(1)] = op.group(1)
        bodies.setdefault(computation, []).append(op.group(1))
      called = re.search(r"calls=%([\w.\-]+)", line)
      if called:
        calls[m.group(1)] = called.group(1)
  for name, computation in calls.items():
    if name not in names:
      inner = [n for n in bodies.get(computation, []) if scope_of(n) != "other"]
      if inner:
        names[name] = max(inner, key=lambda n: SCOPES.index(scope_of(n)))
  # The rest: the scope the instruction's Python stack frames imply (stack_frame_id metadata).
  frames = _stack_scopes(hlo_text)
  for m in re.finditer(r"%([\w.\-]+) = [^\n]*?metadata=\{stack_frame_id=(\d+)", hlo_text):
    if m.group(1) not in names and int(m.group(2)) in frames:
      names[m.group(1)] = frames[int(m.group(2))]
  return names


# Python functions (of hyperjax and of the env) -> the scope they run in, in order of precedence
# along a stack: a loss function wins over the policy it calls, and so on.
FRAME_SCOPES = (("critic_loss_fn", "critic_grad"), ("actor_loss_fn", "actor_grad"),
                ("make_buffer.<locals>.sample", "sample"), ("incremental_update", "polyak"),
                ("_sgd_step", "learn"), ("make_train.<locals>.write", "buffer_write"),
                ("/envs/", "env_step"), ("/brax/", "env_step"), ("/mujoco/", "env_step"),
                ("make_actor_policy.<locals>.apply", "act"))


def _stack_scopes(hlo_text: str) -> dict[int, str]:
  """``{stack frame id: scope}`` from the module's FileNames / FunctionNames / FileLocations /
  StackFrames tables (a frame's ``parent_frame_id`` is its parent's id plus one; 0: none)."""
  def table(name, pattern):
    part = hlo_text.split("\n" + name + "\n", 1)
    return re.findall(pattern, part[1].split("\n\n", 1)[0], re.M) if len(part) == 2 else []
  files = dict(table("FileNames", r'^(\d+) "(.*)"$'))
  funcs = dict(table("FunctionNames", r'^(\d+) "(.*)"$'))
  locs = {i: (files.get(f, ""), funcs.get(g, "")) for i, f, g in
          table("FileLocations", r"^(\d+) \{file_name_id=(\d+) function_name_id=(\d+)")}
  frames = {int(i): (loc, int(parent) - 1) for i, loc, parent in
            table("StackFrames", r"^(\d+) \{file_location_id=(\d+) parent_frame_id=(\d+)")}
  scopes = {}
  for frame in frames:
    where, seen, i = [], set(), frame
    while i in frames and i not in seen:
      seen.add(i)
      loc, i = frames[i]
      where.append("/".join(locs.get(loc, ("", ""))))
    text = "\n".join(where)
    for needle, scope in FRAME_SCOPES:
      if needle in text:
        scopes[frame] = scope
        break
  return scopes


def scope_of(op_name: str) -> str:
  """The innermost of ``SCOPES`` in a scope path such as
  ``jit(chunk)/while/body/learn/while/body/transpose(jvp(critic_grad))/dot_general``."""
  found = "other"
  for part in op_name.split("/"):
    for word in re.findall(r"\w+", part):
      if word in SCOPES:
        found = word
  return found


def kernel_events(trace: dict) -> list[dict]:
  """The kernel events: those of the ``/device:GPU`` processes, else the CPU's HLO thunks."""
  procs = {e["pid"]: e["args"]["name"] for e in trace["traceEvents"]
           if e.get("ph") == "M" and e.get("name") == "process_name"}
  gpu = {pid for pid, name in procs.items() if name.startswith("/device:GPU")}
  events = [e for e in trace["traceEvents"] if e.get("ph") == "X" and "dur" in e]
  if gpu:
    return [e for e in events if e["pid"] in gpu]
  return [e for e in events if "hlo_op" in e.get("args", {})
          and not e["name"].startswith("end: ")
          and not e["args"]["hlo_op"].split(".")[0] in CONTAINERS]


def _instruction(event: dict, names: dict) -> str:
  """The HLO instruction a kernel event ran: its ``hlo_op``, unless that is a command buffer (a
  CUDA graph of many kernels, XLA's default on GPUs), then the kernel's own name, which XLA
  derives from the instruction's (``loop_add_fusion_3`` for ``loop_add_fusion.3``). Library
  kernels (cuBLAS GEMMs) keep their own names."""
  op = event.get("args", {}).get("hlo_op", "")
  if op and not op.startswith("command_buffer"):
    return op
  name = event["name"]
  dotted = re.sub(r"_(\d+)$", r".\1", name)
  return dotted if dotted in names else name


# HLO instructions that launch nothing: views, tuples, constants and control flow.
NOT_KERNELS = ("parameter", "get-tuple-element", "tuple", "bitcast", "constant", "while",
               "conditional", "call", "after-all", "partition-id", "replica-id")


def _computations(hlo_text: str) -> dict[str, list[str]]:
  """``{computation name: its instruction lines}`` of an HLO module's text."""
  comps, current = {}, None
  for line in hlo_text.splitlines():
    head = re.match(r"^(?:ENTRY )?%([\w.\-]+) .*\{\s*$", line)
    if head and " = " not in line.split("{")[0]:
      current = head.group(1)
      comps[current] = []
    elif line.startswith("}"):
      current = None
    elif current:
      comps[current].append(line)
  return comps


def hlo_kernels(hlo_text: str) -> list[dict]:
  """Kernels each loop body of a compiled module launches per trip, by named scope, counted in
  its HLO (no trace needed): every instruction of a body but views, tuples, constants and control
  flow is one kernel (a fusion, a library call, a copy); an instruction without scope metadata
  counts with the one before it. Rows: the entry computation and every ``while`` body, with the
  loop's trip count where XLA knows it (``known_trip_count``)."""
  comps, names = _computations(hlo_text), op_names(hlo_text)
  loops = {}   # body -> (loop instruction, trip count)
  entry = next((m.group(1) for m in re.finditer(r"^ENTRY %([\w.\-]+) ", hlo_text, re.M)), None)
  for lines in comps.values():
    for line in lines:
      m = re.search(r"%([\w.\-]+) = .* while\(.*body=%([\w.\-]+)", line)
      if m:
        trips = re.search(r'"known_trip_count":\{"n":"(\d+)"\}', line)
        loops[m.group(2)] = (m.group(1), int(trips.group(1)) if trips else None)
  rows = []
  for comp in ([entry] if entry else []) + list(loops):
    per_scope, kinds, scope = defaultdict(int), defaultdict(int), "other"
    for line in comps.get(comp, []):
      m = re.match(r"\s*(?:ROOT )?%([\w.\-]+) = (?:\([^=]*\)|\S+) ([\w\-]+)\(", line)
      if not m or m.group(2) in NOT_KERNELS or m.group(2).endswith("-done"):
        continue   # an async pair (fusion-start / fusion-done) is one kernel
      op = m.group(2)
      if op == "custom-call":
        op = "custom-call " + re.search(r'custom_call_target="([^"]+)"', line).group(1)
      elif op == "fusion":
        op = "fusion " + re.search(r"kind=(\w+)", line).group(1)
      kinds[op] += 1
      found = scope_of(names.get(m.group(1), ""))
      scope = found if found != "other" else scope
      per_scope[scope] += 1
    loop, trips = loops.get(comp, (None, 1))
    rows.append(dict(computation=comp, loop=loop, trips=trips, kernels=sum(kinds.values()),
                     scopes=dict(sorted(per_scope.items(), key=lambda kv: -kv[1])),
                     kinds=dict(sorted(kinds.items(), key=lambda kv: -kv[1]))))
  return rows


def hlo_table(rows: list[dict]) -> str:
  lines = ["| computation | loop | trips | kernels per trip | by scope | by kind |",
           "|---|---|---:|---:|---|---|"]
  for r in rows:
    fmt = lambda d: ", ".join(f"{k} {v}" for k, v in d.items())
    lines.append(f"| {r['computation']} | {r['loop'] or 'entry'} | {r['trips'] or '?'} | "
                 f"{r['kernels']} | {fmt(r['scopes'])} | {fmt(r['kinds'])} |")
  return "\n".join(lines)


def busy_time(events: list[dict]) -> float:
  """Microseconds during which at least one of ``events`` ran (the union of their intervals)."""
  total, end = 0.0, float("-inf")
  for start, stop in sorted((e["ts"], e["ts"] + e["dur"]) for e in events):
    if start > end:
      total += stop - start
      end = stop
    elif stop > end:
      total += stop - end
      end = stop
  return total


def summarize(trace_path: str, hlo_text: str = "", iterations: int = 0) -> dict:
  trace = json.load(gzip.open(trace_path))
  events = kernel_events(trace)
  if not events:
    raise ValueError(f"{trace_path}: no kernel events")
  names = op_names(hlo_text)
  start = min(e["ts"] for e in events)
  span = max(e["ts"] + e["dur"] for e in events) - start
  busy = busy_time(events)
  per_scope = defaultdict(lambda: [0, 0.0])
  per_op = defaultdict(lambda: [0, 0.0, ""])
  memcpy, last_scope = 0, defaultdict(lambda: "other")
  for e in sorted(events, key=lambda e: e["ts"]):
    op = _instruction(e, names)
    if "memcpy" in e["name"].lower():
      memcpy += 1
    # A kernel the HLO names no scope for (XLA's passes drop some metadata) is counted in the
    # scope of the kernel before it on its stream: a stream runs its scopes one after another.
    stream = (e.get("pid"), e.get("tid"))
    if op in names and scope_of(names[op]) != "other":
      last_scope[stream] = scope_of(names[op])
    scope = last_scope[stream]
    per_scope[scope][0] += 1
    per_scope[scope][1] += e["dur"]
    key = op
    per_op[key][0] += 1
    per_op[key][1] += e["dur"]
    per_op[key][2] = scope
  n = max(iterations, 1)
  scopes = [dict(scope=s, kernels=c, us=round(t, 1), share=round(t / max(busy, 1e-9), 4),
                 kernels_per_iter=round(c / n, 2), us_per_iter=round(t / n, 2))
            for s, (c, t) in sorted(per_scope.items(), key=lambda kv: -kv[1][1])]
  top = [dict(op=o, scope=s, count=c, us=round(t, 1), mean_us=round(t / c, 2))
         for o, (c, t, s) in sorted(per_op.items(), key=lambda kv: -kv[1][1])[:20]]
  kernel_us = sum(e["dur"] for e in events)
  return dict(trace=trace_path, iterations=iterations, kernels=len(events),
              span_us=round(span, 1), busy_us=round(busy, 1),
              # Kernel time summed over the streams, over the time any ran: 1.0 when they ran
              # one at a time (one stream), more when kernels ran side by side.
              kernel_us=round(kernel_us, 1), concurrency=round(kernel_us / max(busy, 1e-9), 3),
              streams=len({(e.get("pid"), e.get("tid")) for e in events}),
              idle_share=round(1 - busy / max(span, 1e-9), 4), memcpy_events=memcpy,
              named=sum(1 for e in events if _instruction(e, names) in names),
              scopes=scopes, top_ops=top)


def table(s: dict) -> str:
  n = max(s["iterations"], 1)
  lines = [f"{s['kernels']} kernels in {s['span_us'] / 1e3:.1f} ms "
           f"({s['span_us'] / n / 1e3:.3f} ms per iteration over {n}): busy "
           f"{s['busy_us'] / 1e3:.1f} ms, idle {100 * s['idle_share']:.1f}%, "
           f"{s['memcpy_events']} memcpy events, {s['named']} kernels named by the HLO; "
           f"kernel time {s['kernel_us'] / 1e3:.1f} ms over {s['streams']} stream(s), "
           f"concurrency {s['concurrency']:.2f}",
           "", "| scope | kernels / iter | us / iter | share of busy |", "|---|---:|---:|---:|"]
  for r in s["scopes"]:
    lines.append(f"| {r['scope']} | {r['kernels_per_iter']:.1f} | {r['us_per_iter']:.1f} | "
                 f"{100 * r['share']:.1f}% |")
  lines += ["", "| op | scope | count | total us | mean us |", "|---|---|---:|---:|---:|"]
  for r in s["top_ops"]:
    lines.append(f"| {r['op'][:60]} | {r['scope']} | {r['count']} | {r['us']:.0f} | "
                 f"{r['mean_us']:.2f} |")
  return "\n".join(lines)


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("path", help="a perfetto_trace.json.gz or the directory jax.profiler.trace wrote")
  p.add_argument("--hlo", default=None, help="the traced program's HLO text (default: PATH's "
                 "chunk.hlo.txt, if there)")
  p.add_argument("--iterations", type=int, default=0, help="iterations the trace covers")
  p.add_argument("--hlo-only", action="store_true",
                 help="PATH is an HLO text (or a directory with chunk.hlo.txt[.gz]): count the "
                      "kernels of each loop body by scope, no trace needed")
  args = p.parse_args(argv)
  if args.hlo_only:
    try:
      path = args.path
      if os.path.isdir(path):
        path = next((os.path.join(path, n) for n in ("chunk.hlo.txt", "chunk.hlo.txt.gz")
                     if os.path.isfile(os.path.join(path, n))), os.path.join(path, "chunk.hlo.txt"))
      text = (gzip.open(path, "rt") if path.endswith(".gz") else open(path)).read()
      rows = hlo_kernels(text)
    except (OSError, ValueError) as e:
      raise SystemExit(f"trace_summary.py: {e}") from None
    if not rows:
      raise SystemExit(f"trace_summary.py: {path}: no HLO computations")
    print(hlo_table(rows))
    return 0
  try:
    trace = find_trace(args.path)
    hlo_path = args.hlo or os.path.join(args.path, "chunk.hlo.txt")
    hlo = open(hlo_path).read() if os.path.isfile(hlo_path) else ""
    s = summarize(trace, hlo, args.iterations)
  except (OSError, ValueError) as e:
    raise SystemExit(f"trace_summary.py: {e}") from None
  out = os.path.join(args.path if os.path.isdir(args.path) else os.path.dirname(trace),
                     "summary.json")
  with open(out, "w") as f:
    json.dump(s, f, indent=2)
  print(table(s))
  return 0


if __name__ == "__main__":
  sys.exit(main())
