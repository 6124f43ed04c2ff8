#!/usr/bin/env bash
# GPU call 1 of a session: profile the learner's update, pretrain the LLPs (PRESET=fast, 2 seeds
# under vmap: our time-to-threshold, and the LLPs for transfer), determinism of two same-seed
# runs, then Brax's own PPO and SAC on the same env and card. Logs go to stdout; results to $OUT.
# TINY=1: the same steps at CPU scale (point env, smoke preset) to check the script.
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu-out}; mkdir -p "$OUT"
if [ "${TINY:-0}" = 1 ]; then
  PRE="--preset smoke --env point"; PROF="--tiny"; BENCH="--tiny"; CAP=${CAP:-20}
else
  PRE="--preset fast"; PROF="--iters 30"; BENCH=""; CAP=${CAP:-120}
fi
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || true
date -u +%FT%TZ
timeout 150 python experiments/profile_update.py $PROF --out "$OUT"
FLAGS=$(python experiments/profile_update.py --pick "$OUT/profile_update.json" 2>/dev/null | tail -1)
echo "update flags picked from the profile: '${FLAGS}'"
timeout $((CAP + 90)) python -m hyperjax pretrain $PRE --seeds 2 $FLAGS --out runs/pre --force \
  --time-limit "$CAP" --ckpt-every 0
tar czf "$OUT/pre.tgz" runs/pre/config.json runs/pre/metrics.csv runs/pre/llp
timeout 120 python experiments/bench.py $BENCH --parts det --out "$OUT/bench-det"
timeout $((2 * CAP + 150)) python experiments/bench.py $BENCH --parts brax --time-cap "$CAP" \
  --ours-run runs/pre --out "$OUT/bench"
date -u +%FT%TZ
