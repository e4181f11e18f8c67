#!/usr/bin/env bash
# Claim 8 (N_c diverges towards jamming) at a short force window: e = 0, ν ∈ {0.78 … 0.83},
# N = 1000, seed 1, Δt·γ̇ = 1e-4 (2 % accurate there, docs/bench/accuracy.md), 2 strain of
# warm-up and 4 measured, analysed with forces resolved over W = 1e-3 (10 steps; the per-step
# forces of a Δt·γ̇ = 1e-3 run, docs/bench/nc.md) and over W = Δt (per step), against the
# reference e = 0.92, ν = 0.5 (Δt·γ̇ = 1e-3) at the same W. Writes summary tables into
# docs/reproduction/claim8/W*/ and the force correlations of every run. ≈ 10 min on 2 cores.
#
#   docs/reproduction/claim8/run.sh [WORK_DIR]
set -euo pipefail
cd "$(dirname "$0")/../../.."
work=${1:-/tmp/grainflow-claim8}
out=docs/reproduction/claim8
mkdir -p "$work"
cargo build --release -q -p grainflow
g=target/release/grainflow
sim() { # NAME NU E DT
    [[ -f "$work/$1.done" ]] && return
    "$g" simulate workflow/template.toml --quiet --overwrite --out "$work/$1.mcap" \
        --set flow.packing_fraction="$2" --set flow.restitution="$3" --set time.dt="$4" \
        --set time.strain=6 --set time.warmup_strain=2 --set solver.relaxation_rule=fixed --set grains.placement=uniform --set seed=1 --set grains.count=1000
    touch "$work/$1.done"
}
export -f sim; export g work
{
    echo "ref 0.5 0.92 1e-3"
    for nu in 0.78 0.8 0.81 0.82 0.83; do echo "nu$nu $nu 0 1e-4"; done
} | xargs -P 2 -L 1 bash -c 'sim "$@"' _
runs=()
for nu in 0.78 0.8 0.81 0.82 0.83; do runs+=("$work/nu$nu.mcap"); done
for w in 0.001 0; do
    "$g" analyze "${runs[@]}" "$work/ref.mcap" --nc-reference "$work/ref.mcap" \
        --observables forces --force-window "$w" --no-figures --out "$work/W$w" > /dev/null
    mkdir -p "$out/W$w"
    cp "$work/W$w/summary.csv" "$out/W$w/"
    for r in "$work/W$w"/*/force_corr.parquet; do
        n=$(basename "$(dirname "$r")"); mkdir -p "$out/W$w/$n"; cp "$r" "$out/W$w/$n/"
    done
done
echo "wrote $out"
