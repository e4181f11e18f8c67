# The second pass of docs/reproduction.md: the two restitutions of the paper's Figs. 2 and 4
# (e = 0 and 0.92) over its ν range, N = 1000, two seeds, 10 strain after 2 of warm-up, at the
# Δt·γ̇ of docs/bench/accuracy.md (the rules of paper.yaml), and N_c from forces averaged over
# windows of 0.03 strain (Δt-converged: docs/bench/nc.md). ≈ 45 min on 2 cores (release).
out: results/second_pass
grainflow: grainflow
grains: 1000
packing_fractions: [0.5, 0.6, 0.7, 0.75, 0.78, 0.8, 0.81, 0.82, 0.83]
restitutions: [0.0, 0.92]
seeds: [1, 2]
dt: 1.0e-3
dt_rules:
  - {min_packing_fraction: 0.81, restitutions: [0.92], dt: 3.0e-5}
  - {min_packing_fraction: 0.75, restitutions: [0.92], dt: 3.0e-4}
  - {min_packing_fraction: 0.75, restitutions: [0.0], dt: 1.0e-4}
warmup_strain: 2.0
strain: 12.0                  # total, warm-up included
tolerance: 1.0e-4
# The rule the committed grid was run with (the default before 2026-12-21), so that it
# regenerates bit for bit; without it, grainflow's default (adaptive, 1.5-1.7x faster in
# dense flow at the same observables).
relaxation_rule: fixed
# The initial placement the committed grid was run with (the only one before 2026-12-21), for
# the same reason; without it, grainflow's default (stratified, docs/simulator.md).
placement: uniform
analyze_options: "--force-window 0.03"
keep_recordings: false
figures: false
nc_reference: {packing_fraction: 0.5, restitution: 0.92, seed: 1}
