#!/usr/bin/env bash
# Benchmark (not a test): two photoinj builds side by side on the same machine in one run, so that the machine's
# speed cancels. Interleaved pairs of one-thread tracks (FAST nominal, space charge on), user CPU time by
# /usr/bin/time; prints each pair and the median of the ratios.
#   bench/compare_builds.sh NEW_EXE OLD_EXE [SCREEN (cc2_exit)] [PAIRS (5)] [PARTICLES (5000)] [SPACE_CHARGE (on)]
set -euo pipefail
new="$1" old="$2" screen="${3:-cc2_exit}" pairs="${4:-5}" particles="${5:-5000}" sc="${6:-on}"
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
for _ in $(seq "$pairs"); do
  for exe in "$new" "$old"; do
    OMP_NUM_THREADS=1 /usr/bin/time -f "%U" -o "$log" -a "$exe" track --particles "$particles" --screens "$screen" \
      --space-charge "$sc" > /dev/null
  done
done
python3 - "$log" "$screen" <<'PY'
import statistics, sys
t = [float(x) for x in open(sys.argv[1]) if x.strip()]
new, old = t[0::2], t[1::2]
for a, b in zip(new, old):
    print(f"{sys.argv[2]}: new {a:.2f} CPU s, old {b:.2f} CPU s, ratio {a / b:.3f}")
print(f"median ratio new/old: {statistics.median(a / b for a, b in zip(new, old)):.3f}")
PY
