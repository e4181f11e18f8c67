//! Visual replay of grainflow recordings in the [rerun](https://rerun.io) viewer.
//!
//! [`replay`] turns a recording into a rerun stream (saved to `.rrd`, sent to a spawned viewer,
//! or to a running one): the grains as disks with their true radii, coloured by contact network
//! (or speed, or total force), the contacts as force chains, the Lees–Edwards cell, periodic
//! images across the boundaries so the picture is seamless, and the stress and solver time
//! series, on two timelines, `step` and `strain`.
//!
//! Coordinates are scene units (σ) with y flipped, `(x, box_y − y)`, because rerun's 2D view
//! draws y downwards: on screen, y (the gradient direction) points up and the top layer moves
//! to the right, as in the paper's pictures.
//!
//! Entity paths (stable, tested):
//!
//! | path | archetype | what |
//! |---|---|---|
//! | `/cell` | Boxes2D (static) | the primary Lees–Edwards cell `[0, box_x) × [0, box_y)` |
//! | `/grains` | Points2D | grain centres, radii D/2 in σ, colours |
//! | `/grains/images` | Points2D | periodic images within one diameter of the cell |
//! | `/contacts` | LineStrips2D | centre-to-centre segments of active contacts, width ∝ force |
//! | `/series/<name>` | Scalars | time series, the analysis crate's definitions (see [`series`]) |

pub mod colour;
pub mod error;
pub mod scene;
pub mod series;
pub mod stream;

pub use colour::ColourBy;
pub use error::ReplayError;
pub use series::Series;
pub use stream::{ReplayOptions, ReplaySummary, Target, Timings, replay};
