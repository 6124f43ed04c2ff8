#!/usr/bin/env bash
# LLP recipe variants for time-to-6000 (issue "LLP pretraining"), one GPU call: each variant is
# `hyperjax pretrain --preset fast --seeds 1` with one change, time-limited to CAP s (compile
# included), one after the other on one card; a table of the final eval return, env steps and
# throughput comes last. The predictions are written in BENCHMARKS.md before the run.
#   A base:       PRESET=fast as it is: since the eighth session C51 critics (101 atoms over
#                 [-1000, 1000]) and gamma 0.99, 16 updates at batch 2048 per step of 16384
#                 envs in chunks of a quarter episode, four staggered groups of eval envs (since
#                 the sixteenth session, whose U made it the base; 8192 envs in whole-episode
#                 chunks from the eleventh, 4096 before).
#   B bf16:       --critic-dtype bfloat16 (critics' matmuls in bf16, f32 accumulation)
#   C envs16384:  --num-envs 16384 --eval-every 16384000: until the sixteenth session twice the
#                 base's data per iteration; since then the base in whole-episode chunks
#   D fewer-upd:  --updates-per-step 4 --batch-size 16384: twice the samples, a quarter the updates
#   E big-batch:  --updates-per-step 2 --batch-size 32768: twice the samples, 1/8 the updates
#   F gamma97:    --gamma 0.97 over [-500, 500]: C51 with the earlier discount (the eighth
#                 session's H-c51; until then F was gamma 0.99 on scalar critics)
#   G lr1e-3:     --actor-lr 1e-3 --critic-lr 1e-3
#   H scalar:     --critic-atoms 0: one value per critic, gamma 0.99 (the eighth session's F;
#                 until then H was C51 on the scalar base)
#   K b1024x32:   --batch-size 1024 --updates-per-step 32: twice the updates at half the batch
#   M atoms51:    --critic-atoms 51: half the atoms over the same support
#   N envs16384-b4096: --num-envs 16384 --batch-size 4096: twice the data per iteration and
#                 the same replay ratio, at twice the batch
#   P flat:       --flat-optimizer true: Adam and Polyak on each network's raveled parameters
#                 (the same arithmetic in fewer kernels)
#   Q delay:      --env-overlap delay: the updates sample the buffer from before the env step
#   R stream:     --env-overlap stream: Q, with the env step on a second GPU stream
#   S envs4096:   --num-envs 4096: the base before the eleventh session
#   T stagger4:   --num-envs 8192 --eval-every 2048000: the base of the eleventh to fifteenth
#                 sessions with chunks of a quarter episode, four staggered groups of eval envs
#                 (an eval row every 250 iterations instead of every 1,000)
#   U envs16384-stagger4: C with T's staggered evaluation (an eval row every 250 iterations;
#                 every fourth row is the row C would give, at the same time): the base since
#                 the sixteenth session
#   V envs8192:   --num-envs 8192 --eval-every 8192000: the base of the eleventh to fifteenth
#   W envs32768:  --num-envs 32768 --eval-every 8192000: twice the base's data per iteration,
#                 half its replay ratio, the same staggered evaluation (twenty-first session,
#                 H200: 1.5x the env steps/s, 2,993 at 123M env steps; rejected)
#   X envs32768-buf16M: W with --buffer-size 16777216: the 512 iterations of history the base
#                 keeps (W's 8.4M transitions hold 256 of 32768 envs; not run, W rejected)
#   Y stagger8:   --eval-every 2048000: the base with chunks of an eighth of an episode, eight
#                 staggered groups of eval envs (an eval row every 125 iterations, ~2 s on an
#                 H100, instead of every 250): the first passing snapshot is seen sooner
#                 (twenty-first session, H200: the same env steps/s; no gain seen through the
#                 spread between runs of one seed)
# The seventh session's I (16 x 2048) is the base now, and its L (I with gamma 0.99) is H.
# COMBINE=1 then runs Z-combo: the flags of the variants that ended above REF (default: A-base's
# final return on this machine if it ran here, else 6720, the base's (8192 envs) final eval
# after 145 s on an H200 in the eleventh session), of each group of exclusive variants (D E K;
# C N S T U V W X Y; H M) only the best (if none ended above REF, the best variant's flags), for
# CAP_COMBO s (default CAP).
# EXTRA="--steps 200000000": flags added to every variant's command, after the script's own
# `--seeds 1`, so EXTRA="--seeds 4" runs 4 vmapped seeds (the table then shows their mean, and a
# second table each seed's; until the sixteenth session `--seeds 1` came last and won). The
# preset's 123M env steps end a run at ~150 s on an H100 (1.02M env steps/s and the compile); a
# longer CAP needs more steps.
# TARGET=6000: each run also stops once its eval return reaches TARGET (--target-return), which
# leaves time for the next variant.
# COMPILE_CACHE=DIR: the runs use JAX's compilation cache in DIR (default off: every run compiles
# cold, as the times in BENCHMARKS.md do; the CLI's own default is a cache in ~/.cache).
# TINY=1: the same at CPU scale (point env, smoke preset) to check the script.
set -u
export PYTHONWARNINGS=ignore PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu-out}; mkdir -p "$OUT" runs
if [ "${TINY:-0}" = 1 ]; then
  BASE="--preset smoke --env point"; CAP=${CAP:-10}; BIG=64; MID=32; EVERY=6400; BATCH=256
  HUGE=512; BUF=32768
else
  BASE="--preset fast"; CAP=${CAP:-240}; BIG=16384; MID=8192; EVERY=16384000; BATCH=16384
  HUGE=32768; BUF=8388608
fi
declare -A FLAGS=(
  [A-base]=""
  [B-bf16]="--critic-dtype bfloat16"
  [C-envs16384]="--num-envs $BIG --eval-every $EVERY"
  [D-fewer-upd]="--updates-per-step 4 --batch-size $BATCH"
  [E-big-batch]="--updates-per-step 2 --batch-size $HUGE"
  [F-gamma97]="--gamma 0.97 --critic-v-min -500 --critic-v-max 500"
  [G-lr1e-3]="--actor-lr 1e-3 --critic-lr 1e-3"
  [H-scalar]="--critic-atoms 0"
  [K-b1024x32]="--updates-per-step 32 --batch-size $((BATCH / 16))"
  [M-atoms51]="--critic-atoms 51"
  [N-envs16384-b4096]="--num-envs $BIG --eval-every $EVERY --batch-size $((BATCH / 4))"
  [P-flat]="--flat-optimizer true"
  [Q-delay]="--env-overlap delay"
  [R-stream]="--env-overlap stream"
  [S-envs4096]="--num-envs 4096 --eval-every 4096000"   # the preset before the eleventh session
  [T-stagger4]="--num-envs $MID --eval-every $((EVERY / 8))"
  [U-envs16384-stagger4]="--num-envs $BIG --eval-every $((EVERY / 4))"
  [V-envs8192]="--num-envs $MID --eval-every $((EVERY / 2))"   # the base of sessions 11-15
  [W-envs32768]="--num-envs $((BIG * 2)) --eval-every $((EVERY / 2))"
  [X-envs32768-buf16M]="--num-envs $((BIG * 2)) --eval-every $((EVERY / 2))
                        --buffer-size $((BUF * 2))"
  [Y-stagger8]="--eval-every $((EVERY / 8))"
)
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || true
VARIANTS=${VARIANTS:-A-base W-envs32768}
run() {   # NAME CAP FLAGS...
  local name=$1 cap=$2; shift 2
  timeout $((cap + 90)) python -m hyperjax pretrain $BASE "$@" --seeds 1 ${EXTRA:-} \
    ${TARGET:+--target-return $TARGET} --out "runs/tune-$name" \
    --force --time-limit "$cap" --ckpt-every 0 --compile-cache "${COMPILE_CACHE:-off}" 2>&1 \
    | grep -v cuda_timer | tee "runs/tune-$name.log"
  # Each run's log, metrics and config (with the jax version, the device and XLA_FLAGS) under
  # $OUT at once: a call cut off later still returns them.
  cp "runs/tune-$name.log" "$OUT/tune-$name.log"
  cp "runs/tune-$name/metrics.csv" "$OUT/metrics-$name.csv" 2>/dev/null || true
  cp "runs/tune-$name/config.json" "$OUT/config-$name.json" 2>/dev/null || true
}
for v in $VARIANTS; do
  [ -n "${FLAGS[$v]+x}" ] || { echo "unknown variant $v" >&2; exit 2; }
  # REUSE=1: keep a variant already run on this machine (a later call on the same warm machine)
  [ "${REUSE:-0}" = 1 ] && [ -f "runs/tune-$v/metrics.csv" ] && [ -f "runs/tune-$v.log" ] && continue
  run "$v" "$CAP" ${FLAGS[$v]}
done
if [ "${COMBINE:-0}" = 1 ]; then
  # PICK="B-bf16 C-envs16384": combine these; else the rule above on this machine's runs.
  [ -n "${PICK:-}" ] || PICK=$(python - "${REF:-}" $VARIANTS <<'PY'
import csv, sys
ref, variants = sys.argv[1], sys.argv[2:]
final = {}
for v in variants:
  try:
    rows = list(csv.DictReader(open(f"runs/tune-{v}/metrics.csv")))
    last = [float(r["eval_return"]) for r in rows if r["env_steps"] == rows[-1]["env_steps"]]
    final[v] = sum(last) / len(last)   # the mean over the seeds (EXTRA="--seeds n")
  except (OSError, IndexError):
    pass
ref = float(ref) if ref else final.get("A-base", 6720.0)
good = [v for v in final if final[v] > ref and v != "A-base"]
for group in (("D-fewer-upd", "E-big-batch", "K-b1024x32"),
              ("C-envs16384", "N-envs16384-b4096", "S-envs4096", "T-stagger4",
               "U-envs16384-stagger4", "V-envs8192", "W-envs32768", "X-envs32768-buf16M",
               "Y-stagger8"),
              ("H-scalar", "M-atoms51")):
  members = [v for v in good if v in group]
  while len(members) > 1:
    worst = min(members, key=final.get); members.remove(worst); good.remove(worst)
if not good and final:
  good = [max(final, key=final.get)]
print(" ".join(good))
PY
)
  [ -n "$PICK" ] || { echo "COMBINE: no variant has run on this machine; set PICK" >&2; exit 2; }
  echo "COMBINE: $PICK"
  COMBO=""; for v in $PICK; do COMBO="$COMBO ${FLAGS[$v]}"; done
  echo "Z-combo flags:$COMBO" | tee "$OUT/tune-combo-flags.txt"
  run Z-combo "${CAP_COMBO:-$CAP}" $COMBO
  VARIANTS="$VARIANTS Z-combo"
fi
python - "$OUT" "${TARGET:-6000}" $VARIANTS <<'PY' | tee "$OUT/tune.md"
import csv, re, sys
out, target, variants = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
print(f"| variant | env steps | final eval return | best eval return | final eval episode length | train env steps/s | compile s | wall s | first eval >= {target:g}: wall s (env steps) |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
def crossing(rows):   # the first row at or above the target: "wall s (env steps)", or "-"
  first = next((r for r in rows if float(r["eval_return"]) >= target), None)
  return f"{float(first['wall_s']):.1f} ({int(first['env_steps']):,})" if first else "-"
per_seed = {}
for v in variants:
  try:
    seed_rows = list(csv.DictReader(open(f"runs/tune-{v}/metrics.csv")))
    log = open(f"runs/tune-{v}.log").read()
  except OSError:
    print(f"| {v} | not run | | | | | | | |"); continue
  # One row per eval point: the mean over the seeds (EXTRA="--seeds n"), the latest wall time.
  points = {}
  for r in seed_rows:
    points.setdefault(int(r["env_steps"]), []).append(r)
  rows = [{"env_steps": n, "wall_s": max(float(r["wall_s"]) for r in rs),
           **{k: sum(float(r[k]) for r in rs) / len(rs) for k in ("eval_return", "eval_length")}}
          for n, rs in sorted(points.items())]
  rates = re.findall(r"(\d+)k steps/s", log)
  comp = re.search(r"compile ([\d.]+)s\)", log)
  ret = [float(r["eval_return"]) for r in rows]
  print(f"| {v} | {int(rows[-1]['env_steps']):,} | {ret[-1]:.0f} | {max(ret):.0f} | "
        f"{float(rows[-1]['eval_length']):.0f} | "
        f"{rates[-1] + 'k' if rates else '-'} | {comp.group(1) if comp else '-'} | "
        f"{float(rows[-1]['wall_s']):.1f} | {crossing(rows)} |")
  by_seed = {}
  for r in seed_rows:
    by_seed.setdefault(r["seed"], []).append(r)
  if len(by_seed) > 1:
    per_seed[v] = by_seed
# Runs of several seeds (EXTRA="--seeds n"): where each seed passed, as the mean above cannot say.
if per_seed:
  print(f"\n| variant | seed | final eval return | best eval return | first eval >= {target:g}: "
        "wall s (env steps) |")
  print("|---|---:|---:|---:|---:|")
  for v, by_seed in per_seed.items():
    for seed, rs in by_seed.items():
      rs.sort(key=lambda r: int(r["env_steps"]))
      ret = [float(r["eval_return"]) for r in rs]
      print(f"| {v} | {seed} | {ret[-1]:.0f} | {max(ret):.0f} | {crossing(rs)} |")
PY
# One tarball of the logs, configs and metrics (few files come back from a device call).
tar czf "$OUT/tune.tgz" $(for v in $VARIANTS; do ls -d runs/tune-$v.log runs/tune-$v/config.json \
  runs/tune-$v/metrics.csv 2>/dev/null; done)
