# A 2 × 2 grid × 2 seeds of small, short runs: what tests/workflow/run.sh executes end to end (seconds).
out: results/tiny
grainflow: grainflow          # the binary (tests pass target/debug/grainflow)
grains: 100
packing_fractions: [0.6, 0.75]
restitutions: [0.5, 0.92]
seeds: [1, 2]                 # two replicas: combine averages them into one point
dt: 1.0e-3                    # Δt·γ̇
warmup_strain: 0.05
strain: 0.25                  # total, warm-up included
tolerance: 1.0e-4
keep_recordings: false        # delete each recording once it is analysed
figures: false                # per-run figures (the cross-run ones are always drawn)
# Too short for C(ℓ) to decay: N_c against a given length (rows without ⟨ℓ⟩ get null).
nc_reference_length: 1.2
