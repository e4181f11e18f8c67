#!/bin/sh
# Regenerates the "Performance" table of docs/analysis.md.
#
#   crates/grainflow-bench/examples/perf.sh DIR [OLD_BENCH]
#
# Builds the bench example (workspace crates and dependencies at opt-level 2), simulates and
# records the benchmark run (N = 1000, ν = 0.8, e = 0.5, 5000 steps from rest) into DIR with
# the simulator's steps/s, then analyses it (and any DIR/*.mcap given in RECS) with the new
# build and, if OLD_BENCH names an older build of the same example, with that one, alternating,
# twice each, reporting steps/s, MB/s, CPU seconds and peak RSS.
set -eu
dir=$1
old=${2:-}
cd "$(dirname "$0")/../../.."
CARGO_PROFILE_DEV_OPT_LEVEL=2 cargo build -q -p grainflow-bench --example analysis_bench
new=$(ls -t target/debug/examples/analysis_bench-* | grep -v '\.d$' | while read -r f; do
    if grep -q "decode+check" "$f"; then echo "$f"; break; fi; done)
mkdir -p "$dir"
[ -f "$dir/bench5k.mcap" ] || "$new" sim "$dir/bench5k.mcap" 5000
for rec in "$dir/bench5k.mcap" ${RECS:-}; do
    for round in 1 2; do
        if [ -n "$old" ]; then
            /usr/bin/time -f "  old: %U s user, %S s sys, %M KB max RSS" "$old" analyze "$rec"
        fi
        /usr/bin/time -f "  new: %U s user, %S s sys, %M KB max RSS" "$new" analyze "$rec"
    done
done
