# The paper's study (Lois, Lemaître & Carlson): ν up to jamming × a range of restitutions,
# two seeds for error bars across realisations. A dense N = 1000 run is ≈ 10 MB per unit strain
# (compact recordings, the default; ≈ 37 MB full, docs/format.md);
# recordings are deleted once analysed unless keep_recordings is true.
out: results/paper
grainflow: grainflow
grains: 1000
packing_fractions: [0.5, 0.6, 0.7, 0.75, 0.78, 0.8, 0.81, 0.82, 0.83]
restitutions: [0.0, 0.3, 0.5, 0.7, 0.8, 0.92]
seeds: [1, 2]
dt: 1.0e-3                    # Δt·γ̇ where no rule below applies (ν < 0.75: 2 % at 1e-3)
# The Δt·γ̇ at which T, p^s, s^s and the episode ω, p^bc, s^bc are not shown beyond 2 % of their
# Δt → 0 limit (docs/bench/accuracy.md, N = 400, measured at ν = 0.7, 0.8, 0.82 and e = 0, 0.5,
# 0.9; the other ν and e take the rule of the nearest measured scene, e = 0.3 … 0.8 that of 0.5,
# and ν = 0.75, 0.78 that of 0.8, the stricter). ν = 0.8, e = 0.5 is not reached at 3e-5 (ω +6 %
# from 1e-5): those points stay at 3e-5 with that error stated. ν = 0.7, e = 0.9 reads 1e-4 in
# the table from one likely chance cell at 3e-4 (docs/performance.md); 1e-3 is within its errors
# and is used.
dt_rules:
  - {min_packing_fraction: 0.75, restitutions: [0.3, 0.5, 0.7, 0.8], dt: 3.0e-5}
  - {min_packing_fraction: 0.81, restitutions: [0.92], dt: 3.0e-5}
  - {min_packing_fraction: 0.75, restitutions: [0.92], dt: 3.0e-4}
  - {min_packing_fraction: 0.75, restitutions: [0.0], dt: 1.0e-4}
warmup_strain: 5.0
strain: 25.0
tolerance: 1.0e-4
keep_recordings: false
figures: true
nc_reference: {packing_fraction: 0.5, restitution: 0.92, seed: 1}
