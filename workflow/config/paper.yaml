# The paper's study (Lois, Lemaître & Carlson): ν up to jamming × a range of restitutions,
# two seeds for error bars across realisations. A dense N = 1000 run is ≈ 37 MB per unit strain;
# recordings are deleted once analysed unless keep_recordings is true.
out: results/paper
grainflow: grainflow
grains: 1000
packing_fractions: [0.5, 0.6, 0.7, 0.75, 0.78, 0.8, 0.81, 0.82, 0.83]
restitutions: [0.0, 0.3, 0.5, 0.7, 0.8, 0.92]
seeds: [1, 2]
dt: 1.0e-3
dt_overrides:                 # see docs/reproduction.md
  - {packing_fraction: 0.83, restitution: 0.92, dt: 2.5e-4}
warmup_strain: 5.0
strain: 25.0
tolerance: 1.0e-4
keep_recordings: false
figures: true
nc_reference: {packing_fraction: 0.5, restitution: 0.92, seed: 1}
