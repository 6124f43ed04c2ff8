#!/usr/bin/env bash
# GPU call 2: transfer from runs/pre (call 1; else unpacked from gpu-carry/pre.tgz) to the four
# directions: hlp, finetune, zeroshot x SEEDS seeds as one vmapped program per method (the
# 10-minute goal), then figures and the results table. Update flags follow the LLP's run.
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu-out}; mkdir -p "$OUT"
[ -d runs/pre/llp ] || tar xzf gpu-carry/pre.tgz
if [ "${TINY:-0}" = 1 ]; then PRE="--preset smoke"; CAP=${CAP:-30}; else PRE="--preset fast"; CAP=${CAP:-250}; fi
FLAGS=$(python -c "import json; c=json.load(open('runs/pre/config.json'))['config']; print(f\"--critic-dtype {c.get('critic_dtype','float32')} --update-unroll {c.get('update_unroll',1)}\")")
echo "flags from the LLP run: $FLAGS"
date -u +%FT%TZ
T0=$(date +%s)
timeout $((2 * CAP + 200)) python -m hyperjax transfer --dir all --method hlp,finetune,zeroshot \
  --llp runs/pre $PRE --seeds "${SEEDS:-5}" $FLAGS --out runs/tr --force --time-limit "$CAP" \
  --ckpt-every 0 2>&1 | tee "$OUT/transfer.log"
echo "transfer command wall: $(( $(date +%s) - T0 )) s" | tee -a "$OUT/transfer.log"
python -m hyperjax figures --runs runs/pre runs/tr --out "$OUT/fig" 2>&1 | tail -5
tar czf "$OUT/tr.tgz" --exclude=ckpt runs/tr
cat "$OUT/fig/results.md" 2>/dev/null
date -u +%FT%TZ
