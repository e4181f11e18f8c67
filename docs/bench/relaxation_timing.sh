#!/usr/bin/env bash
# CPU time of simulate + record with the default solver, a fixed ω = 1.6 and the adaptive
# relaxation rule, interleaved (issue 13, goal 3; docs/performance.md "Fewer sweeps per step").
# Prints one line per repetition and scene: user, sys and wall seconds of each variant.
#
#   docs/bench/relaxation_timing.sh [GRAINFLOW] [CORE]   > docs/bench/relaxation_timing.txt
#
# N = 1000 (workflow/template.toml), 1 + 3 strain, three repetitions, every process pinned to
# one core. ≈ 80 s.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
g="${1:-$root/target/release/grainflow}"
core="${2:-0}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(lscpu | sed -n 's/^Model name: *//p'), $(git -C "$root" rev-parse --short HEAD), load $(cut -d' ' -f1 /proc/loadavg), core $core"
for r in 1 2 3; do
  for sc in "0.8 0.0" "0.82 0.5" "0.7 0.9"; do
    set -- $sc
    line="rep=$r nu=$1 e=$2"
    for v in fixed sor adaptive; do
      case $v in
        fixed) x=(--set solver.relaxation_rule=fixed) ;;
        sor) x=(--set solver.relaxation=1.6) ;;
        adaptive) x=(--set solver.relaxation_rule=adaptive) ;;
      esac
      /usr/bin/time -o "$work/t" -f "%U %S %e" taskset -c "$core" "$g" simulate \
        "$root/workflow/template.toml" --set flow.packing_fraction="$1" \
        --set flow.restitution="$2" --set time.strain=4.0 --set time.warmup_strain=1.0 \
        "${x[@]}" --out "$work/r.mcap" --overwrite --quiet > /dev/null 2>&1
      line="$line $v[$(cat "$work/t")]"
    done
    echo "$line"
  done
done
echo "# load $(cut -d' ' -f1 /proc/loadavg) at the end"
