#!/bin/bash
# grainflow's T and p against N at one scene (default ν = 0.7, e = 0.5, Δt·γ̇ = 10⁻³, seed 1,
# 2 + 3 strain: the peers bench's settings), to see whether they depend on the system size.
#   NU=0.7 E=0.5 DT=1e-3 NS="1000 4000 8000 8400 16000" docs/bench/peers/nscan.sh [GRAINFLOW]
# 8000 and 8400 straddle the size from which the engine labels grains in space order
# (SPACE_ORDER_MIN_GRAINS = 8192). About 2 min on one core; recordings go to a temporary
# directory, removed at the end.
set -euo pipefail
gf=${1:-target/release/grainflow}
NU=${NU:-0.7}; E=${E:-0.5}; DT=${DT:-1e-3}; SEED=${SEED:-1}; NS=${NS:-"1000 4000 8000 8400 16000"}
root=$(cd "$(dirname "$0")/../../.." && pwd)
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
echo "grainflow $("$gf" --version), ν = $NU, e = $E, Δt·γ̇ = $DT, seed $SEED, 2 + 3 strain (grainflow units: σ, m, 1/γ̇)"
echo
echo "| N | T = δv² | p (contact + kinetic) |"
echo "|---|---|---|"
for n in $NS; do
  "$gf" simulate "$root/workflow/template.toml" --set flow.packing_fraction="$NU" --set flow.restitution="$E" \
    --set time.dt="$DT" --set time.strain=5 --set time.warmup_strain=2 --set grains.count="$n" --set seed="$SEED" \
    --out "$tmp/n$n.mcap" --quiet --overwrite --force > /dev/null
  "$gf" analyze "$tmp/n$n.mcap" --no-figures --observables temperature,stress --out "$tmp/a$n" > /dev/null 2>&1
  python3 - "$tmp/a$n/summary.json" "$n" <<'PYEOF'
import json, sys
d = json.load(open(sys.argv[1])); r = d[0] if isinstance(d, list) else d
print(f"| {sys.argv[2]} | {r['dv2']:.4f} ± {r['dv2_err']:.4f} | {r['p_total']:.3f} ± {r['p_total_err']:.3f} |")
PYEOF
  rm -f "$tmp/n$n.mcap"
done
