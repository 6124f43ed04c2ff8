#!/usr/bin/env bash
# GPU call 3: the hierarchy variants beyond the paper (modulations film, lora, bias, full; depth 3;
# a mixture over the two LLP seeds) on the four directions x SEEDS seeds, each as one program,
# at STEPS env steps per run; metrics come back as one tarball.
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu-out}; mkdir -p "$OUT"
[ -d runs/pre/llp ] || tar xzf gpu-carry/pre.tgz
if [ "${TINY:-0}" = 1 ]; then PRE="--preset smoke"; STEPS=${STEPS:-12800}; else PRE="--preset fast"; STEPS=${STEPS:-512000}; fi
FLAGS=$(python -c "import json; c=json.load(open('runs/pre/config.json'))['config']; print(f\"--critic-dtype {c.get('critic_dtype','float32')} --update-unroll {c.get('update_unroll',1)}\")")
date -u +%FT%TZ
for v in "film:--modulation film" "lora:--modulation lora" "depth3:--levels 3" "mixture:--method mixture" \
         "bias:--modulation bias" "full:--modulation full"; do
  name=${v%%:*}; opts=${v#*:}
  case "$opts" in *--method*) ;; *) opts="--method hlp $opts";; esac
  T0=$(date +%s)
  timeout ${VAR_TIMEOUT:-150} python -m hyperjax transfer --dir all $opts --llp runs/pre $PRE \
    --seeds "${SEEDS:-2}" --steps "$STEPS" $FLAGS --out "runs/var-$name" --force --ckpt-every 0 \
    --quiet 2>&1 | tail -3 | tee -a "$OUT/variants.log"
  echo "variant $name: $(( $(date +%s) - T0 )) s" | tee -a "$OUT/variants.log"
done
tar czf "$OUT/variants.tgz" runs/var-*/config.json runs/var-*/metrics.csv
date -u +%FT%TZ
