#!/usr/bin/env bash
# N_c against Δt·γ̇, the force window W and the run length (issue 11, item 5): regenerates
# docs/bench/nc.md and docs/bench/nc.json.
#
#   docs/bench/nc.sh [WORK_DIR]
#
# Release CLI (built if missing). N = 1000 (scenes/paper_e0_nu080.toml), ν = 0.8, e = 0, two
# seeds (independent packings) at Δt·γ̇ ∈ {1e-3, 3e-4, 1e-4}, 1 strain of warm-up; analysed
# over 8 strain (and over 16 at 1e-3 and 3e-4) at W ∈ {0 (per-step forces, the paper's), 0.01,
# 0.03, 0.1}, and at windows of a few steps (W = 3e-4, 1e-3, 3e-3 on the finer runs), against
# the reference e = 0.92, ν = 0.5 at each W. ≈ 30 min on 2 cores; the
# recordings (≈ 15 GB) stay in WORK_DIR (default /tmp/grainflow-nc) for re-analysis and are
# not needed afterwards.
set -euo pipefail
cd "$(dirname "$0")/../.."
work=${1:-/tmp/grainflow-nc}
mkdir -p "$work"
cargo build --release -q -p grainflow
g=target/release/grainflow
scene=scenes/paper_e0_nu080.toml
windows=(0 0.01 0.03 0.1)

# simulate NAME NU E DT STRAIN SEED: record once; an existing complete recording is kept.
simulate() {
    local out="$work/$1.mcap"
    if [[ -f "$out.done" ]]; then return; fi
    "$g" simulate "$scene" --quiet --overwrite --out "$out" \
        --set flow.packing_fraction="$2" --set flow.restitution="$3" --set time.dt="$4" \
        --set time.strain="$5" --set time.warmup_strain=1 --set seed="$6"
    touch "$out.done"
}

# analyse NAME W RANGE [REFERENCE]: the summary as JSON (forces only).
analyse() {
    local name=$1 w=$2 range=$3 ref=${4:-}
    local tag="$name.W$w.$range"
    local json="$work/$tag.json"
    if [[ -s "$json" ]]; then return; fi
    local refarg=()
    if [[ -n "$ref" ]]; then refarg=(--nc-reference "$work/$ref.mcap"); fi
    "$g" analyze "$work/$name.mcap" --observables forces --force-window "$w" \
        --strain "$range" "${refarg[@]}" --no-figures --json --out "$work/$tag" \
        > "$json.tmp"
    mv "$json.tmp" "$json"
}

export -f simulate analyse
export g scene work

# The reference (binary collisions) and the dense runs, two at a time.
{
    echo "ref 0.5 0.92 1e-3 17 1"
    for seed in 1 2; do
        echo "d1e-3s$seed 0.8 0 1e-3 17 $seed"
        echo "d3e-4s$seed 0.8 0 3e-4 17 $seed"
        echo "d1e-4s$seed 0.8 0 1e-4 9 $seed"
    done
} | xargs -P 2 -L 1 bash -c 'simulate "$@"' _

{
    for w in "${windows[@]}"; do
        echo "ref $w 1..9"
        for seed in 1 2; do
            for dt in 1e-3 3e-4 1e-4; do echo "d${dt}s$seed $w 1..9 ref"; done
            for dt in 1e-3 3e-4; do echo "d${dt}s$seed $w 1..17 ref"; done
        done
    done
    # Windows of a few steps of the finer runs: is the per-step N_c at Δt the windowed N_c at
    # W = Δt (3 and 10 steps of 1e-4 against the per-step values at 3e-4 and 1e-3), and does
    # a window of 3e-3 converge (10 steps of 3e-4, 30 of 1e-4)?
    for w in 0.0003 0.001 0.003; do echo "ref $w 1..9"; done
    for seed in 1 2; do
        for w in 0.0003 0.001 0.003; do echo "d1e-4s$seed $w 1..9 ref"; done
        echo "d3e-4s$seed 0.003 1..9 ref"
    done
} | xargs -P 2 -L 1 bash -c 'analyse "$@"' _

python3 docs/bench/nc_table.py "$work" docs/bench
