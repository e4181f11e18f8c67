#!/usr/bin/env bash
# Soak test of crash safety: a run killed with SIGKILL at random moments, many times, and
# resumed each time (`grainflow simulate --resume`), ends byte-identical to the uninterrupted
# run. A kill before the first chunk leaves no file (the recording is published at its first
# complete chunk), so that round starts afresh.
#
#   tests/soak/kill_resume.sh [KILLS] [SEED]     (defaults: 8 kills, seed 1)
#
# The run is 3 units of strain (SOAK_STRAIN overrides); the kills stop once it is complete.
# tests/run.sh runs the short default (≈ 10 s); a long soak is e.g.
# `SOAK_STRAIN=40 tests/soak/kill_resume.sh 200 7`.
set -euo pipefail
cd "$(dirname "$0")/../.."
kills="${1:-8}"
seed="${2:-1}"
target="${CARGO_TARGET_DIR:-target}"
cargo build --quiet -p grainflow
gf="$target/debug/grainflow"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
# 300 grains in dense inelastic flow, a chunk every 50 steps: an uninterrupted run takes a few
# seconds (debug build; the tight tolerance makes steps slower without making the file larger),
# so random kills land in every phase (packing, first chunk, mid-run, summary); each file stays
# about 47 MB (three at a time: reference, run, resume copy).
cat > "$work/scene.toml" <<'TOML'
seed = 5
[grains]
count = 300
distribution = "bidisperse"
diameter_ratio = 1.4
large_fraction = 0.5
[flow]
packing_fraction = 0.8
restitution = 0.0
[time]
dt = 1e-3
strain = STRAIN
[solver]
tolerance = 1e-6
[record]
flush_every_steps = 50
TOML
sed -i "s/STRAIN/${SOAK_STRAIN:-3.0}/" "$work/scene.toml"
t0=$(date +%s%N)
"$gf" simulate "$work/scene.toml" --out "$work/reference.mcap" --quiet > /dev/null
# The uninterrupted run's wall time in ms: kills are spread over a quarter of it, so that
# several land mid-run however fast the machine is.
run_ms=$(( ($(date +%s%N) - t0) / 1000000 ))
window_ms=$(( run_ms / 4 > 50 ? run_ms / 4 : 50 ))
RANDOM="$seed"
run="$work/run.mcap"
recorded=0
for ((k = 1; k <= kills; k++)); do
    if [[ -e "$run" ]]; then
        "$gf" simulate --resume "$run" --quiet > /dev/null 2>&1 &
    else
        "$gf" simulate "$work/scene.toml" --out "$run" --quiet > /dev/null 2>&1 &
    fi
    pid=$!
    # 0 … a quarter of the run, plus the time a resume spends copying the steps already
    # recorded (about a second per 3000 steps in the debug build), so that kills land after
    # the copy as well.
    ms=$(( RANDOM * 32768 + RANDOM ))
    ms=$(( ms % window_ms ))
    sleep "$(printf '%d.%03d' $((ms / 1000)) $((ms % 1000)))"
    sleep "$((recorded / 3000))"
    kill -9 "$pid" 2> /dev/null || true
    wait "$pid" 2> /dev/null || true
    if [[ -e "$run" ]]; then
        state="$("$gf" inspect "$run" | sed -n 's/^steps *//p')"
        recorded="${state%% *}"
    else
        state="no file yet"
    fi
    echo "soak: kill $k/$kills: $state"
    if [[ "$state" == *": complete;"* ]]; then
        break
    fi
done
landed=$((k > kills ? kills : k - 1))
if [[ -e "$run" ]]; then
    "$gf" simulate --resume "$run" --quiet > /dev/null
else
    "$gf" simulate "$work/scene.toml" --out "$run" --quiet > /dev/null
fi
if cmp -s "$run" "$work/reference.mcap"; then
    echo "soak: $landed kills of an incomplete run, resumed each time: byte-identical to the uninterrupted run"
else
    echo "soak: FAILED: the resumed recording differs from the uninterrupted run" >&2
    exit 1
fi
