#!/usr/bin/env bash
# Copies the finished runs of the full-grid workflow (results/full_grid, made by
# workflow/config/full_grid.yaml) into docs/reproduction/full_grid/runs/ — each run's summary,
# force correlation and simulate log, what `grainflow combine` needs — and redraws the
# cross-run tables and figures from those committed per-run tables alone.
#
#   docs/reproduction/full_grid/collect.sh [GRAINFLOW]     (default: target/release/grainflow)
set -euo pipefail
root="$(cd "$(dirname "$0")/../../.." && pwd)"
gf="${1:-$root/target/release/grainflow}"
src="$root/results/full_grid/runs"
dst="$root/docs/reproduction/full_grid"
mkdir -p "$dst/runs"
for run_dir in "$src"/*/; do
    run="$(basename "$run_dir")"
    [ -f "$run_dir/analysis/summary.parquet" ] || continue
    mkdir -p "$dst/runs/$run/analysis/$run"
    cp "$run_dir/analysis/summary.parquet" "$dst/runs/$run/analysis/"
    cp "$run_dir/analysis/$run/force_corr.parquet" "$dst/runs/$run/analysis/$run/"
    cp "$run_dir/simulate.log" "$dst/runs/$run/"
done
"$gf" combine "$dst"/runs/*/analysis/summary.parquet --nc-reference-run nu0.5_e0.92_s1 \
    --out "$dst"
rm -f "$dst"/*.json
