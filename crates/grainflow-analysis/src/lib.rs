//! Offline analysis of grainflow recordings (to be filled by the analysis issue).
//!
//! Will hold, computed from recordings alone through `grainflow-format` and polars frames: the
//! static stress Σ^s (paper Eq. 3), the collisional stress Σ^bc (Eq. 4), the kinetic stress,
//! pressure and shear ratios, collision frequency, χ (Eq. 6), the kinetic-theory pressure p^kt
//! (Eq. 5), pre-collisional velocity correlations, the force–force correlation C(ℓ) and the
//! cluster size N_c (Eq. 7), contact networks, and the paper's figures.
