#!/usr/bin/env bash
# Every sweep of docs/ldem.md, 4 fields each (seeds 1-4), in 2 worker processes (one thread each),
# with the translation field and again with the pole-grid field (NAME_poles).
# Writes out/ldem/<name>/{sweep.json,table.csv,runs.csv,curves.png,fits.png} and <name>.txt (the
# printed table); a finished sweep is skipped. Usage: assets/ldem/sweeps.sh [name ...]
set -euo pipefail
cd "$(dirname "$0")/../.."
FISSURE=${FISSURE:-.venv/bin/fissure}
OUT=${OUT:-out/ldem}
WORKERS=${WORKERS:-2}
declare -A ARGS=(
  [tension_lc1.5]="tension --lc 1.5"
  [tension_lc10]="tension --lc 10"
  [tension_lc20]="tension --lc 20"
  [tension_lc40]="tension --lc 40"
  [bending_lc1.5]="bending --lc 1.5"
  [bending_lc1.5_tail]="bending --lc 1.5 --sizes small medium --post-peak drop"
  [compression_constrained]="compression --bc constrained --lc 1.5"
  [compression_free]="compression --bc free --lc 1.5"
)
# the same sweeps with the LDEM group's pole-grid field (`--field-method poles`, docs/ldem.md)
for name in "${!ARGS[@]}"; do ARGS[${name}_poles]="${ARGS[$name]} --field-method poles"; done
ORDER=(tension_lc1.5 tension_lc10 tension_lc20 tension_lc40 bending_lc1.5 bending_lc1.5_tail compression_constrained
       compression_free)
ORDER+=("${ORDER[@]/%/_poles}")
mkdir -p "$OUT"
for name in "${@:-${ORDER[@]}}"; do
  [ -f "$OUT/$name/sweep.json" ] && continue
  start=$(date +%s)
  # shellcheck disable=SC2086
  nice -n 10 "$FISSURE" ldem sweep ${ARGS[$name]} --fields 4 --seed 1 --workers "$WORKERS" --out "$OUT/$name" \
    > "$OUT/$name.txt" 2> "$OUT/$name.log"
  echo "$name: $(( $(date +%s) - start )) s wall, load $(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$OUT/walltimes.txt"
done
