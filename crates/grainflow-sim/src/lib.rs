//! grainflow-sim: two-dimensional Contact Dynamics (Moreau–Jean, θ = ½) of rigid frictionless
//! inelastic disks in Lees–Edwards simple shear at constant volume, reproducing Lois, Lemaître
//! & Carlson, "The Breakdown of Kinetic Theory in Granular Shear Flows".
//!
//! Layout: [`scene`] (TOML scenes and validation), [`rng`] (frozen PRNG), [`packing`] (initial
//! configuration), [`lees_edwards`] (box, images, cell list), [`solver`] (NLGS over
//! colour-ordered contact rows), [`parallel`] (the same sweeps on several threads), [`world`] (contact detection, time stepping, stresses), [`sink`] (where steps go), [`record`] (MCAP sink,
//! header, resume), [`budget`] (recording size estimate, free space), [`run`] (driver and progress). See `docs/simulator.md` for the model, the units and the solver's exact laws.

pub mod budget;
mod contact;
pub mod lees_edwards;
pub mod neighbours;
pub mod packing;
pub mod parallel;
pub mod record;
pub mod rng;
pub mod run;
pub mod scene;
pub mod sink;
pub mod solver;
pub mod world;

pub use run::{Progress, RunError, RunSummary, emit_current, run_scene, run_until};
pub use scene::{DEFAULT_SCENE, ResolvedScene, Scene, SceneError, with_overrides};
pub use sink::{
    ControlFlow, FnSink, MemorySink, NullSink, OwnedStep, RunEnd, StepSink, StepView, StopWhen,
};
pub use world::{SimError, World};
