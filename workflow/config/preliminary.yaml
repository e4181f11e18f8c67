# A first pass over the paper's grid, one seed and 10 strain per point (2 of warm-up), N = 1000:
# minutes on 2 cores (release build). Its tables and figures are in docs/reproduction/; the
# errors are blocking errors within one run, not across seeds.
out: results/preliminary
grainflow: grainflow
grains: 1000
packing_fractions: [0.5, 0.6, 0.7, 0.75, 0.78, 0.8, 0.81, 0.82, 0.83]
restitutions: [0.0, 0.3, 0.5, 0.7, 0.8, 0.92]
seeds: [1]
dt: 1.0e-3
# Points that need a smaller step: at 1e-3 the solver hit max_sweeps on 4755 of 10 000 steps
# here (overlap 1.17 σ); at 2.5e-4 every step converged (docs/reproduction.md).
dt_overrides:
  - {packing_fraction: 0.83, restitution: 0.92, dt: 2.5e-4}
warmup_strain: 2.0
strain: 10.0
tolerance: 1.0e-4
# The rule the committed grid was run with (the default before 2026-12-21), so that it
# regenerates bit for bit; without it, grainflow's default (adaptive, 1.5-1.7x faster in
# dense flow at the same observables).
relaxation_rule: fixed
# The initial placement the committed grid was run with (the only one before 2026-12-21), for
# the same reason; without it, grainflow's default (stratified, docs/simulator.md).
placement: uniform
keep_recordings: false
figures: false
nc_reference: {packing_fraction: 0.5, restitution: 0.92, seed: 1}
