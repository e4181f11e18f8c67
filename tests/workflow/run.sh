#!/usr/bin/env bash
# The sweep workflow (workflow/Snakefile): the Slurm profile dry-runs the paper's grid, and a
# 2 × 2 grid × 2 seeds of tiny runs executes end to end with the debug binary, its cross-run table
# holding one row per run and its point table one row per grid point (two replicas each). Part of
# tests/run.sh.
set -euo pipefail
cd "$(dirname "$0")/../.."
target="${CARGO_TARGET_DIR:-target}"
cargo build --quiet -p grainflow
gf="$(cd "$target/debug" && pwd)/grainflow"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
sm=(.venv/bin/snakemake -s workflow/Snakefile --directory "$work")

# The paper's grid on a cluster: 9 ν × 6 e × 2 seeds simulations, no cluster needed for -n.
plan="$("${sm[@]}" --configfile workflow/config/paper.yaml --profile workflow/profiles/slurm -n --quiet rules)"
grep -Eq "^simulate +108$" <<< "$plan" || { echo "workflow: slurm dry run: $plan" >&2; exit 1; }

# The tiny grid, locally.
"${sm[@]}" --configfile workflow/config/tiny.yaml --config "grainflow=$gf" --cores 2 --quiet > "$work/log" 2>&1 \
    || { cat "$work/log" >&2; exit 1; }
count() { .venv/bin/python -c 'import csv,sys; print(sum(1 for _ in csv.DictReader(open(sys.argv[1]))))' "$1"; }
rows=$(count "$work/results/tiny/study/summary.csv")
[ "$rows" = 8 ] || { echo "workflow: the cross-run table has $rows rows, expected 8 (4 points × 2 seeds)" >&2; exit 1; }
points=$(count "$work/results/tiny/study/points.csv")
[ "$points" = 4 ] || { echo "workflow: the point table has $points rows, expected 4" >&2; exit 1; }
replicas=$(.venv/bin/python -c 'import csv,sys; print(sorted({r["runs"] for r in csv.DictReader(open(sys.argv[1]))}))' \
    "$work/results/tiny/study/points.csv")
[ "$replicas" = "['2']" ] || { echo "workflow: points should average 2 runs each, got $replicas" >&2; exit 1; }
# Recordings are deleted once analysed (keep_recordings: false); the summaries stay.
if ls "$work"/results/tiny/runs/*/*.mcap > /dev/null 2>&1; then
    echo "workflow: recordings left behind" >&2; exit 1
fi
echo "workflow: slurm dry run plans 108 simulations; the tiny 2 × 2 × 2-seed grid ran end to end, 8 runs in 4 points"
