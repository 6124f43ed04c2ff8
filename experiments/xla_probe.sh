#!/usr/bin/env bash
# Compile time and chunk throughput of `hyperjax pretrain`'s programs under several XLA_FLAGS
# settings and seed counts, one fresh process each (XLA reads its flags at start-up), one GPU
# call: `experiments/compile_probe.py` per setting, then a table.
#   SETTINGS: XLA_FLAGS settings, one per line (default below: the CLI's Triton-off flag alone,
#             and with XLA's command buffers (CUDA graphs) extended to while loops and
#             conditionals, which is where the learner's gradient updates run).
#   SEEDS:    seed counts under vmap, run with the first setting (default "1"; e.g. "1 8 16").
#   PROBE:    compile_probe.py's arguments (default "--preset fast").
#   VARIANTS: more runs with the first setting, one per line: extra compile_probe.py arguments
#             (config overrides), optionally followed by "|" and extra XLA flags, e.g.
#             "--env-overlap stream | --xla_gpu_enable_latency_hiding_scheduler=true".
# TINY=1: the point task's smoke preset on the CPU, to check the script.
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu-out}; mkdir -p "$OUT"
HERE=$(cd "$(dirname "$0")" && pwd)
if [ "${TINY:-0}" = 1 ]; then PROBE=${PROBE:---preset smoke --env point}; else PROBE=${PROBE:---preset fast}; fi
TRITON=$(cd "$HERE/.." && python -c 'from hyperjax.cli import FAST_COMPILE_XLA_FLAG; print(FAST_COMPILE_XLA_FLAG)') \
  || { echo "xla_probe.sh: cannot import hyperjax" >&2; exit 2; }
SETTINGS=${SETTINGS:-"$TRITON
$TRITON --xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL
$TRITON --xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL --xla_gpu_graph_min_graph_size=1"}
SEEDS=${SEEDS:-1}
case "$SETTINGS${VARIANTS:-}" in *'\n'*)
  echo "xla_probe.sh: SETTINGS or VARIANTS holds a literal \\n; separate settings by real newlines" >&2
  exit 2 ;;
esac
LOG="$OUT/xla_probe.jsonl"; : > "$LOG"
probe() {   # FLAGS SEEDS [EXTRA ARGS]
  # One line to the log: the probe's JSON, or why it failed (XLA's "Unknown flag" line, which on
  # the GPU is followed by its whole flag list; otherwise the last line, e.g. a Python error).
  local flags=$1 seeds=$2 out; shift 2
  out=$(XLA_FLAGS="$flags" timeout "${PROBE_TIMEOUT:-240}" python "$HERE/compile_probe.py" $PROBE \
    --seeds "$seeds" "$@" 2>&1 | grep -v cuda_timer)
  { grep -m1 -o "Unknown flag.*" <<< "$out" || tail -1 <<< "$out"; } | tee -a "$LOG"
}
first=""
while IFS= read -r flags; do
  [ -n "$flags" ] || continue
  [ -n "$first" ] || first=$flags
  probe "$flags" 1
done <<< "$SETTINGS"
for n in $SEEDS; do
  [ "$n" = 1 ] || probe "$first" "$n"
done
while IFS= read -r line; do
  [ -n "$line" ] || continue
  args=${line%%|*}; extra=""
  case "$line" in *"|"*) extra=${line#*|} ;; esac
  probe "$first $extra" 1 $args
done <<< "${VARIANTS:-}"
python - "$LOG" <<'PY' | tee "$OUT/xla_probe.md"
import json, sys
rows = []
for line in open(sys.argv[1]):
  try:
    rows.append(json.loads(line))
  except ValueError:
    rows.append(dict(error=line.strip()[:120]))
base = next((r for r in rows if r.get("seeds") == 1 and "chunk_median_s" in r), None)
print("| XLA_FLAGS | options | seeds | compile s | chunk s | env steps/s (all seeds) | chunk vs first "
      "| chunk temporaries GiB |")
print("|---|---|---:|---:|---:|---:|---:|---:|")
for r in rows:
  if "error" in r:
    print(f"| failed: {r['error']} | | | | | | | |"); continue
  ratio = r["chunk_median_s"] / base["chunk_median_s"] if base else float("nan")
  options = " ".join([f"{k}={v}" for k, v in sorted(r.get("overrides", {}).items())]
                     + ([f"compile cache {r['compile_cache']}"] if r.get("compile_cache") else [])
                     ) or "-"
  print(f"| `{r['xla_flags'].strip()}` | {options} | {r['seeds']} | {r['compile_s']:.1f} | "
        f"{r['chunk_median_s']:.2f} | {r['env_steps_per_s']:,} | {ratio:.2f}x | "
        f"{r.get('chunk_temp_gb', float('nan')):.3f} |")
PY
