# The full grid of docs/reproduction.md: the paper's ν range × six restitutions, N = 1000, two
# seeds, 10 strain after 2 of warm-up, each point at the Δt·γ̇ of docs/bench/accuracy.md (the
# rules of paper.yaml), N_c from forces averaged over windows of 0.03 strain (Δt-converged:
# docs/bench/nc.md). The runs at e ∈ {0, 0.92} and ν ≥ 0.75 are exactly those of
# second_pass.yaml (same scene fields, so the same recordings bit for bit). The shorter runs of the paper config
# (25 strain) would take 4–7 h here; this one takes the time stated in docs/reproduction.md.
out: results/full_grid
grainflow: grainflow
grains: 1000
packing_fractions: [0.5, 0.6, 0.7, 0.75, 0.78, 0.8, 0.81, 0.82, 0.83]
restitutions: [0.0, 0.3, 0.5, 0.7, 0.8, 0.92]
seeds: [1, 2]
dt: 1.0e-3
dt_rules:
  - {min_packing_fraction: 0.75, restitutions: [0.3, 0.5, 0.7, 0.8], dt: 3.0e-5}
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
# The initial placement (docs/simulator.md, "Initial state"). The ν ≤ 0.7 points were run again
# with stratified placement (the default since 2026-12-21): uniform placement seeds a box-sized
# mean flow there that outlives the measured strain (δv² +3.7 ± 1.5 % at ν = 0.7, e = 0.5,
# docs/bench/secondary_flow.md). The ν ≥ 0.75 points keep the uniform placement they were run
# with: no effect measured at ν = 0.8 (docs/bench/secondary_flow_nu080*.md), but δv² ≈ 3 % high
# at ν = 0.75 (docs/bench/secondary_flow_nu075.md; docs/reproduction.md says what it leaves).
placement: stratified
placement_rules:
  - {min_packing_fraction: 0.75, placement: uniform}
analyze_options: "--force-window 0.03"
keep_recordings: false
figures: false
nc_reference: {packing_fraction: 0.5, restitution: 0.92, seed: 1}
