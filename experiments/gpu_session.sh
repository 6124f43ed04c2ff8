#!/usr/bin/env bash
# The GPU measurements of one device session, as three calls of under 10 minutes each on one warm
# machine (each call's limit), run as `bash experiments/gpu_session.sh STAGE`:
#   1: pretrain the LLPs (PRESET=fast, 2 seeds under vmap, time-limited to CAP s; TARGET=6000
#      also stops them once their mean eval return reaches 6,000, and TARGET_CHECK=1000 checks the
#      params at a chunk's end once a row is within 1,000 of it); the zero-shot evaluation
#      of that LLP on the four directions (ZEROSHOT=0 skips it); seed scaling (1, 4, 16 seeds under
#      vmap) with compile time and each program's device memory (SCALING=0 skips it).
#      PRETRAIN=0 skips the pretraining and uses the LLP already in runs/pre or in the tarball
#      $LLP_TGZ (default gpu-carry/pre.tgz).
#   2: the transfer goal run: 4 directions x {hlp, finetune} x 5 seeds x 1.04M env steps (the
#      preset's 1,024,000 rounded up to whole chunks), one command; both methods' programs
#      compile together before the first runs. Its command wall-clock is the goal's number.
#      TR_ARGS="--actor-lr 3e-6 ...": more transfer options (also for stage 1's zero-shot run);
#      DIRS=-x,-y: these directions only (default all; stage 1's zero-shot run too), so that
#      one call holds both methods' ten seeds for two directions (20 runs each);
#      METHODS=hlp: other methods than hlp,finetune (one per call when a weight list of
#      TR_ARGS="--actor-anchor 0.1,0.2" makes each method's program too long for both in one).
#      TCAP=290: each method's training time limit in s (stage 1's zero-shot run too), and
#      GOAL_TIMEOUT=575 stage 2's command's; raise both for more runs or steps (40 HLP runs:
#      346 s on an H200).
#   3: the zero-shot evaluation again (ZEROSHOT=0 skips it); Brax's own PPO and SAC
#      time-to-threshold on the same env and card, next to our pretrain run (PPO_CAP, SAC_CAP s;
#      BRAX=ppo or BRAX=sac runs one of them; OURS_RUN=runs/tune-A-base takes ours from another
#      run directory than runs/pre).
# The run directories come back as tarballs under $OUT (runs/pre also as the LLP for later stages
# on a fresh machine: unpack it into gpu-carry/ and carry that). TINY=1: the same steps at CPU
# scale (point env, smoke preset) to check the script.
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu-out}; mkdir -p "$OUT"
STAGE=${1:?usage: gpu_session.sh 1|2|3}
if [ "${TINY:-0}" = 1 ]; then
  PRE="--preset smoke --env point"; TR="--preset smoke"; BENCH="--tiny"; CAP=20; TCAP=60
  COUNTS=1,2
else
  PRE="--preset fast"; TR="--preset fast"; BENCH=""; CAP=${CAP:-110}; TCAP=${TCAP:-290}
  COUNTS=${COUNTS:-1,4,16}
fi
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || true
python -c "import jax; print('jax', jax.__version__, jax.devices()[0].device_kind)"
date -u +%FT%TZ
# The fourth session's timed LLP: docs/gpu-2026-12-13-s4/pre.tgz; the thirty-sixth's, which passed
# 6,000: docs/gpu-2026-12-21-s36/pre.tgz.
LLP_TGZ=${LLP_TGZ:-gpu-carry/pre.tgz}
[ -d runs/pre/llp ] || { [ -f "$LLP_TGZ" ] && tar xzf "$LLP_TGZ"; }

transfer() {   # METHODS OUTDIR TIMEOUT
  local t0; t0=$(date +%s)
  timeout "$3" python -m hyperjax transfer --dir="${DIRS:-all}" --method "$1" --llp runs/pre $TR \
    --seeds "${SEEDS:-5}" --out "$2" --force --time-limit "$TCAP" --ckpt-every 0 \
    ${TR_ARGS:-} 2>&1 \
    | tee "$OUT/$(basename "$2").log"
  echo "transfer $1 command wall: $(( $(date +%s) - t0 )) s" | tee -a "$OUT/$(basename "$2").log"
  # Config and metrics only: 20 runs' params can pass the 16 MB a returned file may have (the
  # first H100 goal run's tarball did, and its per-direction metrics were lost with the machine).
  tar czf "$OUT/$(basename "$2").tgz" "$2/config.json" "$2/metrics.csv"
}

case "$STAGE" in
  1)
    if [ "${PRETRAIN:-1}" = 1 ]; then   # PRETRAIN=0: keep the LLP in runs/pre (or $LLP_TGZ)
      t0=$(date +%s)
      timeout $((CAP + 120)) python -m hyperjax pretrain $PRE --seeds 2 --out runs/pre --force \
        --time-limit "$CAP" ${TARGET:+--target-return $TARGET} \
        ${TARGET_CHECK:+--target-check $TARGET_CHECK} --ckpt-every 0 2>&1 \
        | tee "$OUT/pre.log"
      echo "pretrain command wall: $(( $(date +%s) - t0 )) s" | tee -a "$OUT/pre.log"
      tar czf "$OUT/pre.tgz" runs/pre/config.json runs/pre/metrics.csv runs/pre/llp
    fi
    # The zero-shot row of the transfer table (evaluation only, about a minute), unless ZEROSHOT=0.
    [ "${ZEROSHOT:-1}" = 1 ] && transfer zeroshot runs/tr-zeroshot 150
    # Seed scaling, unless SCALING=0.
    [ "${SCALING:-1}" = 1 ] && timeout "${SEEDS_TIMEOUT:-330}" python experiments/bench.py $BENCH \
      --parts seeds --seed-counts "$COUNTS" --out "$OUT/seeds" 2>&1 | tee "$OUT/seeds.log" ;;
  2)   # no compile cache: the goal counts compilation
    transfer "${METHODS:-hlp,finetune}" runs/tr-goal "${GOAL_TIMEOUT:-575}" ;;
  3)
    [ "${ZEROSHOT:-1}" = 1 ] && transfer zeroshot runs/tr-zeroshot 120
    # The caps (and the time limit) of the trainers that run only: BRAX=ppo needs no SAC_CAP.
    case "${BRAX:-brax}" in
      ppo) CAPS="ppo:${PPO_CAP:-300}"; LIMIT=${PPO_CAP:-300} ;;
      sac) CAPS="sac:${SAC_CAP:-150}"; LIMIT=${SAC_CAP:-150} ;;
      *) CAPS="ppo:${PPO_CAP:-300},sac:${SAC_CAP:-150}"; LIMIT=$((${PPO_CAP:-300} + ${SAC_CAP:-150})) ;;
    esac
    timeout $((${LIMIT%.*} + 120)) python experiments/bench.py $BENCH --parts "${BRAX:-brax}" \
      --brax-caps "$CAPS" ${BRAX_STEPS:+--brax-steps "$BRAX_STEPS"} --ours-run "${OURS_RUN:-runs/pre}" --out "$OUT/bench" 2>&1 \
      | tee "$OUT/bench.log" ;;
  *) echo "unknown stage $STAGE (expected 1, 2 or 3)" >&2; exit 2 ;;
esac
date -u +%FT%TZ
