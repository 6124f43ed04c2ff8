#!/usr/bin/env bash
# One GPU call: pretrain (fast) -> transfer to the four directions (hlp, finetune, zeroshot) ->
# figures and table; logs and small outputs under $OUT. Usage: bash experiments/gpu_session.sh
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
PRE_LIMIT=${PRE_LIMIT:-210}; TR_LIMIT=${TR_LIMIT:-120}; SEEDS=${SEEDS:-2}
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
python -m hyperjax pretrain --preset fast --out runs/pre --force --time-limit "$PRE_LIMIT" 2>&1 | tee "$OUT/pretrain.log"
python -m hyperjax transfer --dir all --method hlp,finetune,zeroshot --llp runs/pre --preset fast \
  --seeds "$SEEDS" --out runs/tr --force --time-limit "$TR_LIMIT" 2>&1 | tee "$OUT/transfer.log"
python -m hyperjax figures --runs runs/pre runs/tr --out "$OUT/fig" 2>&1 | tail -5
tar czf "$OUT/metrics.tgz" runs/*/metrics.csv runs/*/config.json
cat "$OUT/fig/results.md" 2>/dev/null
