#!/usr/bin/env bash
# The sensitivity study of docs/ldem.md: tension at b = 50 and 200 mm, 4 fields (seeds 1-4),
# Lc = 1.5 mm, one unstated choice changed per row. Writes out/ldem/sensitivity/<row>/sweep.json;
# then `python assets/ldem/tables.py sensitivity` prints the table.
set -euo pipefail
cd "$(dirname "$0")/../.."
FISSURE=${FISSURE:-.venv/bin/fissure}
OUT=${OUT:-out/ldem/sensitivity}
WORKERS=${WORKERS:-2}
run() {  # name, extra flags...
  local name=$1; shift
  [ -f "$OUT/$name/sweep.json" ] && return 0
  nice -n 10 "$FISSURE" ldem sweep tension --sizes 50 200 --fields 4 --seed 1 --workers "$WORKERS" \
    --out "$OUT/$name" --quiet "$@" > "$OUT/$name.txt"
}
mkdir -p "$OUT"
run baseline
run area_continuum --boundary-area continuum
run damping_0 --damping 0
run damping_250 --damping 250
run damping_4000 --damping 4000
run damping_16000 --damping 16000
run dt_0.45 --dt-safety 0.45
run field_fft --field-method fft
run field_spectral --field-method spectral
run mass_volume --mass-rule volume
run mass_bars --mass-rule bars
run rate_0.05 --rate 0.05
run precision_f64 --precision f64
run top_x_held --top-x held
