#!/usr/bin/env bash
# Whole runs of the scene where over-relaxed solves of single steps carried a different static
# pressure (ν = 0.7, e = 0, Δt·γ̇ = 10⁻⁴; docs/performance.md "Fewer sweeps per step"): the
# default solver against solver.relaxation_rule = "adaptive", four seeds each, N = 1000,
# 1 strain of warm-up + 4 strain. Prints each run's summary values and the seed means with the
# replica errors of the point tables (larger of the seeds' spread and their own errors, / √n),
# and the steps that did not converge within solver.max_sweeps (5000) in each run.
#
#   docs/bench/relaxation_hard_case.sh [GRAINFLOW] [WORK_DIR]   (≈ 4 min on 2 cores)
#
# Another scene: NU, E, DT, N, SEEDS (count), WARMUP and STRAIN in the environment, e.g.
# NU=0.8 E=0.9 DT=1e-4 N=400 SEEDS=8 STRAIN=3 (the accuracy study's scene where the rule's s^bc
# was off by 4 %).
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
g="${1:-$root/target/release/grainflow}"
work="${2:-$(mktemp -d)}"
mkdir -p "$work"
export NU="${NU:-0.7}" E="${E:-0.0}" DT="${DT:-1e-4}" N="${N:-1000}" SEEDS="${SEEDS:-4}"
export WARMUP="${WARMUP:-1.0}" STRAIN="${STRAIN:-4.0}"
echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(git -C "$root" rev-parse --short HEAD), load $(cut -d' ' -f1 /proc/loadavg); ν = $NU, e = $E, Δt·γ̇ = $DT, N = $N, $SEEDS seeds, $WARMUP + $STRAIN strain"
run() {
  local rule=$1 seed=$2 out="$work/$1-$2"
  local x=(--set solver.relaxation_rule="$rule")
  "$g" simulate "$root/workflow/template.toml" --set flow.packing_fraction="$NU" \
    --set flow.restitution="$E" --set time.dt="$DT" --set grains.count="$N" \
    --set time.strain="$(python3 -c "print($WARMUP + $STRAIN)")" \
    --set time.warmup_strain="$WARMUP" --set seed="$seed" "${x[@]}" --out "$out.mcap" \
    --overwrite --quiet > /dev/null 2> "$out.log"
  "$g" analyze "$out.mcap" --out "$out" --no-figures --observables stress,temperature,collisions > /dev/null 2>&1
  rm -f "$out.mcap"
}
export -f run; export g root work
for s in $(seq "$SEEDS"); do printf '%s\n' "fixed:$s" "adaptive:$s"; done |
  xargs -P 2 -I{} bash -c 'r={}; run "${r%%:*}" "${r##*:}"'
python3 - "$work" "$SEEDS" <<'PY'
import json, math, sys
work, seeds = sys.argv[1], range(1, int(sys.argv[2]) + 1)
names = ["dv2", "p_s", "s_s", "omega", "p_bc", "s_bc", "p_kt_over_p_bc"]
rows = {}
for rule in ("fixed", "adaptive"):
    runs = [json.load(open(f"{work}/{rule}-{s}/summary.json"))[0] for s in seeds]
    rows[rule] = {}
    for n in names:
        v = [r[n] for r in runs]
        e = [r[n + "_err"] or 0.0 for r in runs]
        m = sum(v) / len(v)
        spread = (sum((x - m) ** 2 for x in v) / (len(v) - 1)) ** 0.5
        own = (sum(x * x for x in e) / len(e)) ** 0.5
        rows[rule][n] = (m, max(spread, own) / math.sqrt(len(v)), v)
import re
for rule in ("fixed", "adaptive"):
    counts = []
    for s in seeds:
        m = re.search(r"(\d+) step\(s\) did not converge", open(f"{work}/{rule}-{s}.log").read())
        counts.append(int(m.group(1)) if m else 0)
    print(f"{rule}: steps that did not converge within solver.max_sweeps, per seed: {counts}")
print()
print("| observable | default (seed mean ± error) | adaptive | adaptive / default − 1 |")
print("|---|---|---|---|")
for n in names:
    (a, ea, _), (b, eb, _) = rows["fixed"][n], rows["adaptive"][n]
    d = b / a - 1
    ed = abs(b / a) * math.hypot(ea / a, eb / b)
    print(f"| {n} | {a:.4g} ± {ea:.2g} | {b:.4g} ± {eb:.2g} | {100*d:+.1f} ± {100*ed:.1f} % |")
PY
