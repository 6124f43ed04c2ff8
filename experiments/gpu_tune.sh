#!/usr/bin/env bash
# LLP recipe variants for time-to-6000 (issue "LLP pretraining"), one GPU call: each variant is
# `hyperjax pretrain --preset fast --seeds 1` with one change, time-limited to CAP s (compile
# included), one after the other on one card; a table of the final eval return, env steps and
# throughput comes last. The predictions are written in BENCHMARKS.md before the run.
#   A base:       PRESET=fast as it is (since the seventh session 16 updates at batch 2048 per step
#                 of 4096 envs, which was I; until then 8 at 8192). D, E, I, K, L set their
#                 updates and batch outright, so they mean the same against either base.
#   B bf16:       --critic-dtype bfloat16 (critics' matmuls in bf16, f32 accumulation)
#   C envs8192:   --num-envs 8192: twice the data per iteration, half the replay ratio
#   D fewer-upd:  --updates-per-step 4 --batch-size 16384: the same samples, half the updates
#   E big-batch:  --updates-per-step 2 --batch-size 32768: the same samples, a quarter of the updates
#   F gamma99:    --gamma 0.99 (the paper's discount; the preset's 0.97 with 3-step returns)
#   G lr1e-3:     --actor-lr 1e-3 --critic-lr 1e-3
#   H c51:        --critic-atoms 101: distributional critics over [-500, 500] (as in FastTD3)
#   I b2048x16:   --batch-size 2048 --updates-per-step 16: twice the updates at a quarter the batch
#   K b1024x32:   --batch-size 1024 --updates-per-step 32: four times the updates at 1/8 the batch
#   L b2048x16-g99: I and F together
# COMBINE=1 then runs Z-combo: the flags of the variants that ended above REF (default 3201, the
# base's return at ~100 s on an H100 in the seventh session, when it ran as I), of I, K and L only
# the best (if none ended above REF, the best variant's flags), for CAP_COMBO s (default CAP).
# With gamma 0.99 and C51 together the C51 support widens to [-1000, 1000] (gamma 0.99 returns
# reach ~600).
# The sixth GPU session ran the earlier set (base 2048 envs; C was --num-envs 4096, now the base).
# EXTRA="--steps 120000000": flags added to every variant's command (the preset's 40.96M env
# steps end a run at ~135 s on an H100, so a longer CAP needs more steps).
# TINY=1: the same at CPU scale (point env, smoke preset) to check the script.
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu-out}; mkdir -p "$OUT" runs
if [ "${TINY:-0}" = 1 ]; then
  BASE="--preset smoke --env point"; CAP=${CAP:-10}; BIG=64; EVERY=6400; BATCH=256; HUGE=512
else
  BASE="--preset fast"; CAP=${CAP:-100}; BIG=8192; EVERY=8192000; BATCH=16384; HUGE=32768
fi
declare -A FLAGS=(
  [A-base]=""
  [B-bf16]="--critic-dtype bfloat16"
  [C-envs8192]="--num-envs $BIG --eval-every $EVERY"
  [D-fewer-upd]="--updates-per-step 4 --batch-size $BATCH"
  [E-big-batch]="--updates-per-step 2 --batch-size $HUGE"
  [F-gamma99]="--gamma 0.99"
  [G-lr1e-3]="--actor-lr 1e-3 --critic-lr 1e-3"
  [H-c51]="--critic-atoms 101"
  [I-b2048x16]="--updates-per-step 16 --batch-size $((BATCH / 8))"
  [K-b1024x32]="--updates-per-step 32 --batch-size $((BATCH / 16))"
  [L-b2048x16-g99]="--updates-per-step 16 --batch-size $((BATCH / 8)) --gamma 0.99"
)
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || true
VARIANTS=${VARIANTS:-A-base K-b1024x32 H-c51 F-gamma99}
run() {   # NAME CAP FLAGS...
  local name=$1 cap=$2; shift 2
  timeout $((cap + 90)) python -m hyperjax pretrain $BASE "$@" ${EXTRA:-} --seeds 1 --out "runs/tune-$name" \
    --force --time-limit "$cap" --ckpt-every 0 2>&1 | grep -v cuda_timer | tee "runs/tune-$name.log"
  # Each run's log and metrics under $OUT at once: a call cut off later still returns them.
  cp "runs/tune-$name.log" "$OUT/tune-$name.log"
  cp "runs/tune-$name/metrics.csv" "$OUT/metrics-$name.csv" 2>/dev/null || true
}
for v in $VARIANTS; do
  [ -n "${FLAGS[$v]+x}" ] || { echo "unknown variant $v" >&2; exit 2; }
  # REUSE=1: keep a variant already run on this machine (a later call on the same warm machine)
  [ "${REUSE:-0}" = 1 ] && [ -f "runs/tune-$v/metrics.csv" ] && [ -f "runs/tune-$v.log" ] && continue
  run "$v" "$CAP" ${FLAGS[$v]}
done
if [ "${COMBINE:-0}" = 1 ]; then
  # PICK="F-gamma99 H-c51": combine these; else the rule above on this machine's runs.
  [ -n "${PICK:-}" ] || PICK=$(python - "${REF:-3201}" $VARIANTS <<'PY'
import csv, sys
ref, variants = float(sys.argv[1]), sys.argv[2:]
final = {}
for v in variants:
  try:
    final[v] = float(list(csv.DictReader(open(f"runs/tune-{v}/metrics.csv")))[-1]["eval_return"])
  except (OSError, IndexError):
    pass
good = [v for v in final if final[v] > ref and v != "A-base"]
batch = [v for v in good if v in ("I-b2048x16", "K-b1024x32", "L-b2048x16-g99")]
while len(batch) > 1:
  worst = min(batch, key=final.get); batch.remove(worst); good.remove(worst)
if not good and final:
  good = [max(final, key=final.get)]
print(" ".join(good))
PY
)
  [ -n "$PICK" ] || { echo "COMBINE: no variant has run on this machine; set PICK" >&2; exit 2; }
  echo "COMBINE: $PICK"
  COMBO=""; for v in $PICK; do COMBO="$COMBO ${FLAGS[$v]}"; done
  if [[ "$COMBO" == *"--gamma 0.99"* && "$COMBO" == *"--critic-atoms"* ]]; then
    COMBO="$COMBO --critic-v-min -1000 --critic-v-max 1000"
  fi
  echo "Z-combo flags:$COMBO" | tee "$OUT/tune-combo-flags.txt"
  run Z-combo "${CAP_COMBO:-$CAP}" $COMBO
  VARIANTS="$VARIANTS Z-combo"
fi
python - "$OUT" $VARIANTS <<'PY' | tee "$OUT/tune.md"
import csv, re, sys
out, variants = sys.argv[1], sys.argv[2:]
print("| variant | env steps | final eval return | best eval return | final eval episode length | train env steps/s | compile s | wall s |")
print("|---|---:|---:|---:|---:|---:|---:|---:|")
for v in variants:
  try:
    rows = list(csv.DictReader(open(f"runs/tune-{v}/metrics.csv")))
    log = open(f"runs/tune-{v}.log").read()
  except OSError:
    print(f"| {v} | not run | | | | | | |"); continue
  rates = re.findall(r"(\d+)k steps/s", log)
  comp = re.search(r"compile ([\d.]+)s\)", log)
  ret = [float(r["eval_return"]) for r in rows]
  print(f"| {v} | {int(rows[-1]['env_steps']):,} | {ret[-1]:.0f} | {max(ret):.0f} | "
        f"{float(rows[-1]['eval_length']):.0f} | "
        f"{rates[-1] + 'k' if rates else '-'} | {comp.group(1) if comp else '-'} | "
        f"{float(rows[-1]['wall_s']):.1f} |")
PY
# One tarball of the logs, configs and metrics (few files come back from a device call).
tar czf "$OUT/tune.tgz" $(for v in $VARIANTS; do ls -d runs/tune-$v.log runs/tune-$v/config.json \
  runs/tune-$v/metrics.csv 2>/dev/null; done)
