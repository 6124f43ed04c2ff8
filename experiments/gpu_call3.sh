#!/usr/bin/env bash
# GPU call 3: the hierarchy variants beyond the paper (modulations film, lora, bias, full,
# film-pre; depth 3; a mixture over the two LLP seeds) on the four directions x SEEDS seeds, each as one program,
# at STEPS env steps per run; metrics come back as one tarball, and each variant's log.
#   VARIANTS=lora,bias,depth3: only these, in this order (default all seven: film, lora, depth3,
#   mixture, bias, full, film-pre); VAR_TIMEOUT=150: each variant's command's limit in s (a run cut off
#   keeps the metrics rows of its chunks so far); LLP_TGZ: the pretrain run's tarball to use
#   when runs/pre holds none (default gpu-carry/pre.tgz; the thirty-sixth session's LLP, which
#   passed 6,000: docs/gpu-2026-12-21-s36/pre.tgz).
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
ALL="film lora depth3 mixture bias full film-pre"
VARIANTS=${VARIANTS:-${ALL// /,}}
for name in ${VARIANTS//,/ }; do
  case " $ALL " in *" $name "*) ;; *)
    echo "gpu_call3.sh: unknown variant '$name' in VARIANTS (choose from ${ALL// /, })" >&2
    exit 2 ;;
  esac
done
OUT=${OUT:-runs/gpu-out}; mkdir -p "$OUT"
LLP_TGZ=${LLP_TGZ:-gpu-carry/pre.tgz}
[ -d runs/pre/llp ] || tar xzf "$LLP_TGZ" || exit
if [ "${TINY:-0}" = 1 ]; then PRE="--preset smoke"; STEPS=${STEPS:-12800}; else PRE="--preset fast"; STEPS=${STEPS:-512000}; fi
FLAGS=$(python -c "import json; c=json.load(open('runs/pre/config.json'))['config']; print(f\"--critic-dtype {c.get('critic_dtype','float32')} --update-unroll {c.get('update_unroll',1)}\")")
date -u +%FT%TZ
names=()
for name in ${VARIANTS//,/ }; do
  case "$name" in
    film|film-pre|lora|bias|full) opts="--method hlp --modulation $name" ;;
    depth3) opts="--method hlp --levels 3" ;;
    mixture) opts="--method mixture" ;;
  esac
  T0=$(date +%s)
  timeout "${VAR_TIMEOUT:-150}" python -m hyperjax transfer --dir all $opts --llp runs/pre $PRE \
    --seeds "${SEEDS:-2}" --steps "$STEPS" $FLAGS --out "runs/var-$name" --force --ckpt-every 0 \
    2>&1 | grep -v cuda_timer | tee "$OUT/var-$name.log" | tail -3 | tee -a "$OUT/variants.log"
  echo "variant $name: $(( $(date +%s) - T0 )) s" | tee -a "$OUT/variants.log"
  names+=("runs/var-$name")
done
tar czf "$OUT/variants.tgz" $(for d in "${names[@]}"; do ls "$d"/config.json "$d"/metrics.csv 2>/dev/null; done)
date -u +%FT%TZ
