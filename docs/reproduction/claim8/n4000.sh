#!/usr/bin/env bash
# Finite-size check of claim 8: e = 0, ν = 0.81 and 0.82 at N = 4000 (half cell ≈ 31 σ against
# 20 σ at N = 1000), otherwise as run.sh (seed 1, Δt·γ̇ = 1e-4, 2 + 4 strain), analysed at
# W = 1e-3 against run.sh's reference recording (run run.sh first, same WORK_DIR). ≈ 10 min on
# 2 cores; ≈ 11 GB of recordings per run in WORK_DIR.
#
#   docs/reproduction/claim8/n4000.sh [WORK_DIR]
set -euo pipefail
cd "$(dirname "$0")/../../.."
work=${1:-/tmp/grainflow-claim8}
out=docs/reproduction/claim8/N4000
cargo build --release -q -p grainflow
g=target/release/grainflow
for nu in 0.81 0.82; do
    "$g" simulate workflow/template.toml --quiet --overwrite --out "$work/n4000_nu$nu.mcap" \
        --set flow.packing_fraction="$nu" --set flow.restitution=0 --set time.dt=1e-4 \
        --set time.strain=6 --set time.warmup_strain=2 --set solver.relaxation_rule=fixed --set grains.placement=uniform --set seed=1 --set grains.count=4000 &
done
wait
mkdir -p "$out"
for nu in 0.81 0.82; do
    "$g" analyze "$work/n4000_nu$nu.mcap" "$work/ref.mcap" --nc-reference "$work/ref.mcap" \
        --observables forces --force-window 0.001 --no-figures --out "$work/W_n4000_$nu" > /dev/null
    cp "$work/W_n4000_$nu/summary.csv" "$out/summary_nu$nu.csv"
    n="n4000_nu$nu"; mkdir -p "$out/$n"; cp "$work/W_n4000_$nu/$n/force_corr.parquet" "$out/$n/"
done
echo "wrote $out"
