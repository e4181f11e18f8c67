//! The built-in observables (see `docs/observables.md` for formulas, units and equations).

pub mod collisions;
pub mod forces;
pub mod networks;
pub mod stress;
pub mod temperature;
pub mod vcorr;
