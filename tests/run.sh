#!/usr/bin/env bash
# The project's whole test suite: every Rust test (cargo-nextest), then the third-party reader
# checks (Python `mcap` + `mcap-protobuf-support` decoding recordings from their embedded schema,
# full and compact).
# This is the README's test command and what .ci/run calls.
set -euo pipefail
cd "$(dirname "$0")/.."
tests/setup-python.sh
target="${CARGO_TARGET_DIR:-target}"
cargo nextest run --workspace --no-fail-fast
cargo run --quiet -p grainflow-format --example interop_fixture -- "$target/interop"
.venv/bin/python tests/interop/check_mcap.py "$target/interop"
# Compact recordings (schema 2): the same runs recorded full and compact, fixed and adaptive
# steps; numpy rebuilds the derived columns from the embedded schema's formulas, bit for bit.
grainflow="$target/debug/grainflow"
mkdir -p "$target/interop"
for variant in fixed adaptive; do
    set_adaptive=()
    if [ "$variant" = adaptive ]; then
        set_adaptive=(--set time.stepping=adaptive --set solver.activation=predictive)
    fi
    for enc in full compact; do
        "$grainflow" simulate --quiet --overwrite tests/interop/compact.toml "${set_adaptive[@]}" \
            --set record.encoding=$enc --out "$target/interop/$variant-$enc.mcap" >/dev/null
    done
done
.venv/bin/python tests/interop/check_compact.py \
    "$target/interop/fixed-full.mcap" "$target/interop/fixed-compact.mcap" \
    "$target/interop/adaptive-full.mcap" "$target/interop/adaptive-compact.mcap"
# The replay written by grainflow-replay's fixture test is read back by the matching rerun-sdk.
.venv/bin/python tests/replay/check_rrd.py "$target/tmp/replay/clusters.rrd" "$target/tmp/replay/clusters.mcap" \
    --frames 12 --clusters "0,1,2;4,5" --idle 3 --at-step 2
# The committed sample recording, replayed by the replay's fixture test, read back the same way.
.venv/bin/python tests/replay/check_rrd.py "$target/tmp/replay/sample.rrd" recordings/sample-nu080-e050.mcap \
    --frames 31 --series-points 301
# Crash safety: SIGKILL at random moments and --resume each time ends byte-identical.
tests/soak/kill_resume.sh
# The sweep workflow: Slurm dry run of the paper's grid, a tiny grid end to end.
tests/workflow/run.sh
# The notebooks, executed cell by cell (a cell that raises fails the suite).
GRAINFLOW="$(cd "$target/debug" && pwd)/grainflow" .venv/bin/python tests/notebooks/execute.py notebooks/*.ipynb
