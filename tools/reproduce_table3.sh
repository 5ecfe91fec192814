#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
# The paper-scale CC2 result (docs/results.md, "Table 3"), every step resumable, so that it can be run across
# interruptions or machines: re-running it continues where it stopped and skips what is finished.
#
#   1. data:  (data/ holds cc2_fine.h5, whole-beam labels and the quiet start, and cc2_fine_window.h5, the earlier
#             scan with a +-5% energy window at cc2_exit and pseudo-random emission; docs in data/README.md) when the
#             CC2 dataset (--cc2, default DATA/cc2_fine.h5) is missing: examples/scans/cc2_fine.toml in two strided
#             shards -> DATA/cc2_fine_s{0,1}of2.h5, merged into it (4347 points); and
#             examples/scans/gun_fine.toml -> DATA/gun_fine.h5 (4599 points to gun_exit). `scan --resume` continues a
#             shard (its journal keeps every finished point) and does nothing to a finished one.
#   2. gun:   the five-member gun ensemble, examples/training/gun_ensemble.toml -> OUT/gun_mix_ens5.h5;
#             with --gun small, examples/training/gun_small.toml on DATA/gun_small.h5 (examples/scans/gun_small.toml,
#             1092 points, kept in git; scanned, ~8 min, only when missing) -> OUT/gun_small_ens5.h5 (~5 min)
#   3. CC2:   for each seed, the five-member CC2 ensemble from the gun ensemble (--init-from), the committed recipe
#             examples/training/cc2.toml (--recipe) ->
#             OUT/cc2_ens5_seed<S>.h5; `train --resume` keeps the finished members of an interrupted ensemble.
#             OUT/cc2_recipe.txt records the recipe's path and SHA-256 and the CC2 dataset's name: a later run with
#             another recipe or dataset into the same OUT is refused (its finished models would be skipped as if they
#             were the other's).
#   4. table: evaluate --points-out for each seed and tools/analysis/paper_tables.py --table 3 over the seeds
#             (validation MAE against the paper's Table 3, bootstrap band, how many seeds meet each target);
#             Table 2 for the gun ensemble too, as context: it is the transfer start, not the gun result (that one,
#             gun.toml tested on examples/scans/gun_heldout.toml, is in docs/results.md and the README).
#
# Usage: bash tools/reproduce_table3.sh [--data DIR] [--out DIR] [--seeds "1 2 3"] [--jobs N] [--until STEP]
#                                       [--gun fine|small] [--init-from GUN.h5] [--recipe TRAIN.toml] [--cc2 F.h5]
#   --data DIR   datasets (default the repository's data/, which git keeps: docs in data/README.md)
#   --cc2 F.h5   the CC2 dataset (default DIR/cc2_fine.h5), scanned there when missing
#   --out DIR    models, tables and logs (default the repository's out/table3)
#   --seeds      CC2 training seeds (default "1 2 3")
#   --until STEP stop after step data, gun or cc2 (default: all four)
#   --gun        the gun ensemble the CC2 ensembles start from: fine (default, the recorded recipe: gun_fine.h5,
#                ~1.5-2 h with its scan) or small (gun_small.h5, already in data/: ~5 min; a deviation, logged)
#   --init-from  start the CC2 ensembles from this gun ensemble instead (skips gun_fine and step 2; a deviation
#                from the recorded recipe, to be said beside any table it makes)
#   --recipe F   the CC2 training config (default the quarter-turn recipe;
#                examples/training/cc2_ensemble_capped.toml is the same without quarter turns)
# Cost on 2 cores (docs/results.md): gun_fine ~1-1.7 h, cc2_fine ~2-4 h, the gun ensemble ~25 min, each CC2
# ensemble ~35-65 min. Environment: P (the photoinj executable, default build/release/bin/photoinj).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
P=${P:-$ROOT/build/release/bin/photoinj}
DATA=$ROOT/data
OUT=$ROOT/out/table3
SEEDS="1 2 3"
JOBS=$(nproc)
UNTIL=table
INIT=
GUN=fine
RECIPE=$ROOT/examples/training/cc2.toml
CC2=
while [ $# -gt 0 ]; do
  case "$1" in
    --data) DATA=$2; shift 2 ;;
    --out) OUT=$2; shift 2 ;;
    --seeds) SEEDS=$2; shift 2 ;;
    --jobs) JOBS=$2; shift 2 ;;
    --until) UNTIL=$2; shift 2 ;;
    --init-from) INIT=$2; shift 2 ;;
    --gun) GUN=$2; shift 2 ;;
    --recipe) RECIPE=$2; shift 2 ;;
    --cc2) CC2=$2; shift 2 ;;
    *) echo "reproduce_table3.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done
# Paths given are relative to where the script was started; it then works from the repository root (examples/
# and tools/ are read from there).
P=$(realpath -m "$P")
DATA=$(realpath -m "$DATA")
RECIPE=$(realpath -m "$RECIPE")
OUT=$(realpath -m "$OUT")
[ -z "$INIT" ] || INIT=$(realpath -m "$INIT")
CC2=$(realpath -m "${CC2:-$DATA/cc2_fine.h5}")
cd "$ROOT"
case "$UNTIL" in data|gun|cc2|table) ;; *) echo "reproduce_table3.sh: --until: data, gun, cc2 or table, not '$UNTIL'" >&2; exit 2 ;; esac
case "$GUN" in fine|small) ;; *) echo "reproduce_table3.sh: --gun: fine or small, not '$GUN'" >&2; exit 2 ;; esac
[ -f "$RECIPE" ] || { echo "reproduce_table3.sh: --recipe $RECIPE: no such file" >&2; exit 2; }
[ -x "$P" ] || { echo "reproduce_table3.sh: $P is not an executable (bash tools/build.sh first, or set P)" >&2; exit 2; }
mkdir -p "$DATA" "$OUT"
log() { echo "[$(date -u +%FT%TZ)] $*" | tee -a "$OUT/reproduce.log" >&2; }
log "photoinj $("$P" --version | head -1); data $DATA, out $OUT, seeds $SEEDS, jobs $JOBS, gun ${INIT:-$GUN}"

recipe_id="$(basename "$RECIPE") $(sha256sum < "$RECIPE" | cut -d' ' -f1) on $(basename "$CC2")"
if [ -e "$OUT/cc2_recipe.txt" ] && [ "$(cat "$OUT/cc2_recipe.txt")" != "$recipe_id" ]; then
  echo "reproduce_table3.sh: $OUT holds CC2 ensembles of another recipe or dataset ($(cat "$OUT/cc2_recipe.txt")); give another --out" >&2
  exit 2
fi
if [ ! -e "$OUT/cc2_recipe.txt" ] && compgen -G "$OUT/cc2_ens5_seed*.h5*" > /dev/null; then
  echo "reproduce_table3.sh: $OUT holds CC2 ensembles of an unrecorded recipe (made before cc2_recipe.txt); give another --out" >&2
  exit 2
fi
echo "$recipe_id" > "$OUT/cc2_recipe.txt"
log "CC2 recipe $recipe_id"

scan() {  # scan CONFIG OUT.h5 [--shard I/N]: fresh, or --resume of what is there (a no-op when finished)
  local cfg=$1 out=$2; shift 2
  local resume=()
  if [ -e "$out" ] || [ -e "$out.journal" ]; then resume=(--resume); fi
  log "scan $cfg $* -> $out ${resume[*]}"
  "$P" scan "$cfg" --out "$out" --jobs "$JOBS" --progress lines "${resume[@]}" "$@"
}

# 1. data
if [ ! -e "$CC2" ]; then
  for s in 0 1; do scan examples/scans/cc2_fine.toml "$DATA/cc2_fine_s${s}of2.h5" --shard "$s/2"; done
  log "merge -> $CC2"
  "$P" merge "$DATA/cc2_fine_s0of2.h5" "$DATA/cc2_fine_s1of2.h5" --out "$CC2"
fi
GUN_DATA=
if [ -z "$INIT" ]; then
  GUN_DATA=$DATA/gun_$GUN.h5
  # gun_small.h5 is kept in git finished: scanned only when missing (a --resume of it would be a no-op anyway).
  if [ "$GUN" = fine ] || [ ! -e "$GUN_DATA" ] || [ -e "$GUN_DATA.journal" ]; then scan "examples/scans/gun_$GUN.toml" "$GUN_DATA"; fi
  "$P" describe "$GUN_DATA" > "$OUT/gun_${GUN}_table1.txt"
fi
"$P" describe "$CC2" > "$OUT/cc2_table1.txt"
[ "$UNTIL" = data ] && exit 0

train() {  # train OUT.h5 ARGS...: skipped when OUT.h5 exists (train writes it only when every member is done)
  local out=$1; shift
  if [ -e "$out" ]; then log "have $out"; return; fi
  local resume=()
  [ -e "$out.partial.h5" ] && resume=(--resume)
  log "train $* -> $out ${resume[*]}"
  "$P" train --out "$out" --quiet "${resume[@]}" "$@" >> "${out%.h5}.train.txt"
}

# 2. gun
if [ -n "$GUN_DATA" ]; then
  if [ "$GUN" = fine ]; then
    INIT=$OUT/gun_mix_ens5.h5
    train "$INIT" --data "$GUN_DATA" --screen gun_exit --config examples/training/gun_ensemble.toml
  else
    INIT=$OUT/gun_small_ens5.h5
    log "--gun small: the CC2 ensembles start from the gun_small ensemble (not the recorded recipe's gun_mix_ens5.h5)"
    train "$INIT" --data "$GUN_DATA" --screen gun_exit --config examples/training/gun_small.toml
  fi
  GUN_TABLE=1
else
  [ -e "$INIT" ] || { echo "reproduce_table3.sh: --init-from $INIT: no such file" >&2; exit 2; }
  log "CC2 ensembles start from $INIT (not the recorded recipe's gun_mix_ens5.h5)"
  GUN_TABLE=
fi
[ "$UNTIL" = gun ] && exit 0

# 3. CC2, one ensemble per seed, all of one recipe
for s in $SEEDS; do
  train "$OUT/cc2_ens5_seed$s.h5" --data "$CC2" --screen cc2_exit --seed "$s" \
    --init-from "$INIT" --config "$RECIPE"
done
[ "$UNTIL" = cc2 ] && exit 0

# 4. table
points=()
for s in $SEEDS; do
  "$P" evaluate --model "$OUT/cc2_ens5_seed$s.h5" --data "$CC2" \
    --points-out "$OUT/cc2_ens5_seed${s}_points.csv" > "$OUT/cc2_ens5_seed${s}_evaluate.txt"
  points+=("$OUT/cc2_ens5_seed${s}_points.csv")
done
if [ -n "$GUN_TABLE" ]; then
  g=$(basename "$INIT" .h5)
  "$P" evaluate --model "$INIT" --data "$GUN_DATA" --points-out "$OUT/${g}_points.csv" > "$OUT/${g}_evaluate.txt"
  /usr/bin/python3 tools/analysis/paper_tables.py --table 2 "$OUT/${g}_points.csv" \
    --json "$OUT/table2.json" | tee "$OUT/table2.txt"
fi
/usr/bin/python3 tools/analysis/paper_tables.py --table 3 "${points[@]}" --json "$OUT/table3.json" | tee "$OUT/table3.txt"
log "done: $OUT/table2.txt, $OUT/table3.txt"
