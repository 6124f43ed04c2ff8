#!/usr/bin/env bash
# Profile of a pretraining chunk on the GPU, one call: `compile_probe.py --trace` on the `fast`
# preset with 100-step chunks (100 iterations, the same per-iteration work as the preset's
# 1000-step chunks, and a trace small enough to read), then `trace_summary.py`'s table of device
# time per named scope (act, env_step, buffer_write, sample, critic_grad, critic_adam,
# actor_grad, actor_adam, polyak). Then, unless PROBES=0, `xla_probe.sh` with the same short
# chunks (XLA_FLAGS settings and the seed counts in SEEDS, default "1 8 16").
#   EXTRA="--critic-dtype bfloat16": config flags added to the traced program's.
# Results under $OUT: trace_summary.json, chunk.hlo.txt.gz (the traced program), xla_probe.*.
# TINY=1: the point task's smoke preset on the CPU, to check the script.
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu-out}; mkdir -p "$OUT"
HERE=$(cd "$(dirname "$0")" && pwd)
if [ "${TINY:-0}" = 1 ]; then
  SHORT="--preset smoke --env point"
else
  SHORT="--preset fast --episode-length 100 --eval-every 1638400"   # 100 iterations of 16384 envs
fi
FLAG=$(cd "$HERE/.." && python -c 'from hyperjax.cli import FAST_COMPILE_XLA_FLAG; print(FAST_COMPILE_XLA_FLAG)') \
  || { echo "gpu_profile.sh: cannot import hyperjax" >&2; exit 2; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || true
TRACE=$(mktemp -d "${TMPDIR:-/tmp}/hyperjax-trace.XXXXXX")
XLA_FLAGS=${XLA_FLAGS:-$FLAG} timeout "${TRACE_TIMEOUT:-240}" python "$HERE/compile_probe.py" \
  $SHORT ${EXTRA:-} --chunks 2 --trace "$TRACE" 2>&1 | grep -v cuda_timer | tee "$OUT/trace_probe.log"
cp "$TRACE/summary.json" "$OUT/trace_summary.json" 2>/dev/null || echo "gpu_profile.sh: no trace summary" >&2
gzip -c "$TRACE/chunk.hlo.txt" > "$OUT/chunk.hlo.txt.gz" 2>/dev/null || true
if [ "${PROBES:-1}" != 0 ]; then
  PROBE="$SHORT" SEEDS="${SEEDS:-1 8 16}" OUT="$OUT" bash "$HERE/xla_probe.sh"
fi
