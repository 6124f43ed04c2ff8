#!/usr/bin/env bash
# The README's CPU results, end to end on a CPU (the `cpu` preset; ~1.5 hours on 2 cores):
# LLP pretraining (2 seeds), transfer to the four directions with hlp / finetune / zeroshot and
# the variants beyond the paper (modulations film, bias, lora; a depth-3 cascade; a mixture over
# the LLP's two seeds), each as one vmapped program of 4 directions x SEEDS seeds, then Figure 2,
# Figure 3, the results tables and videos. `full` (the whole weight matrices generated) is left
# out by default: on 2 cores it ran ~0.4k env steps/s for 8 runs (hadamard: ~3.5k), about an hour
# for this budget (the README's row: VARIANTS=full SEEDS=1, 34 minutes).
#   bash experiments/cpu_results.sh            # writes runs/cpu-*/ and runs/cpu-figures/
#   VARIANTS="film full" STEPS=128000 bash experiments/cpu_results.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
SEEDS=${SEEDS:-2}
# The README's budgets: 394,240 env steps of LLP pretraining and 228,096 per transfer run (the
# presets' 400k and 256k rounded down to whole chunks, as `steps` was rounded when this ran; it
# now rounds up, so the exact budgets are spelled out here).
PRE_STEPS=${PRE_STEPS:-394240}
STEPS=${STEPS:-228096}
VARIANTS=${VARIANTS:-film bias lora depth3 mixture}
PRE=runs/cpu-pre
[ -d "$PRE/llp" ] || $PY -m hyperjax pretrain --preset cpu --seeds 2 --steps "$PRE_STEPS" --out "$PRE"
run() {   # name, transfer options...
  local name=$1; shift
  [ -f "runs/cpu-$name/methods_done.json" ] && return 0
  local t0; t0=$(date +%s)
  $PY -m hyperjax transfer --dir all --llp "$PRE" --preset cpu --seeds "$SEEDS" --steps "$STEPS" \
    --out "runs/cpu-$name" --force --ckpt-every 0 "$@"
  echo "[cpu_results] $name: $(( $(date +%s) - t0 )) s"
}
run tr --method hlp,finetune,zeroshot
runs=(runs/cpu-tr)
for v in $VARIANTS; do
  case $v in
    film|bias|lora|full) run "$v" --method hlp --modulation "$v" ;;
    depth3) run depth3 --method hlp --levels 3 ;;
    mixture) run mixture --method mixture ;;
    *) echo "cpu_results: unknown variant $v" >&2; exit 2 ;;
  esac
  runs+=("runs/cpu-$v")
done
# The paper's comparison (Figures 2 and 3: hlp vs finetune, zeroshot), then every variant.
$PY -m hyperjax figures --runs "$PRE" runs/cpu-tr --out runs/cpu-figures/paper
$PY -m hyperjax figures --runs "$PRE" "${runs[@]}" --out runs/cpu-figures/all
$PY -m hyperjax render --run "$PRE" --out runs/cpu-figures/render-pre
$PY -m hyperjax render --run runs/cpu-tr --method hlp --dir -y --out runs/cpu-figures/render-hlp
