//! Scene files (TOML) and their validation into a [`ResolvedScene`].
//!
//! Units: lengths in σ, the number-weighted mean grain diameter (the diameters are rescaled so
//! that their mean is exactly 1); masses m = ρ π D²/4 from the areal density ρ; time in the
//! scene's unit, in which the shear rate γ̇ is given (γ̇ = 1 by default, so time = strain).
//! When the scene is sheared, `time.dt`, `time.strain` and `time.warmup_strain` are strains
//! (Δt·γ̇, γ̇·t); when γ̇ = 0 the run length is given in time (`time.duration`,
//! `time.warmup_time`) and `time.dt` is Δt.

use serde::Deserialize;
use std::fmt;

use crate::rng::Rng;

/// Scene text the CLI runs when no scene file is given (N = 500, ν = 0.8, e = 0.5, 3 strain).
pub const DEFAULT_SCENE: &str = include_str!("default_scene.toml");

/// Random stream used for the polydisperse size draw.
const STREAM_SIZES: u64 = 3;

/// A scene as written in TOML (every field optional except where noted; unknown keys rejected).
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Seed of the random initial configuration (default 1).
    pub seed: Option<u64>,
    /// The grains.
    #[serde(default)]
    pub grains: GrainsScene,
    /// Density, restitution and shear.
    #[serde(default)]
    pub flow: FlowScene,
    /// Time step and run length.
    #[serde(default)]
    pub time: TimeScene,
    /// Contact solver.
    #[serde(default)]
    pub solver: SolverScene,
    /// Recording options.
    #[serde(default)]
    pub record: RecordScene,
}

/// `[grains]`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GrainsScene {
    /// Number of grains N (required, ≥ 1).
    pub count: Option<u64>,
    /// "bidisperse" (default), "monodisperse" or "polydisperse".
    pub distribution: Option<String>,
    /// Bidisperse: large/small diameter ratio (default 1.4).
    pub diameter_ratio: Option<f64>,
    /// Bidisperse: number fraction of large grains (default 0.5).
    pub large_fraction: Option<f64>,
    /// Polydisperse: half-width w, diameters uniform in [1 − w, 1 + w] before rescaling (default 0.2).
    pub polydispersity: Option<f64>,
    /// Areal mass density ρ (default 1).
    pub areal_density: Option<f64>,
}

/// `[flow]`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FlowScene {
    /// Packing fraction ν (required).
    pub packing_fraction: Option<f64>,
    /// Normal restitution coefficient e ∈ [0, 1] (required).
    pub restitution: Option<f64>,
    /// Shear rate γ̇ ≥ 0 (default 1); 0 means a plain periodic box.
    pub shear_rate: Option<f64>,
    /// Initial granular temperature T₀ = ⟨|δv|²⟩ (both components), default 0.
    pub initial_temperature: Option<f64>,
    /// Box aspect ratio L_x/L_y (default 1).
    pub aspect_ratio: Option<f64>,
}

/// `[time]`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeScene {
    /// Δt·γ̇ when sheared, Δt otherwise (default 1e-3).
    pub dt: Option<f64>,
    /// Run length as total strain γ̇ t (sheared scenes).
    pub strain: Option<f64>,
    /// Run length as time.
    pub duration: Option<f64>,
    /// Warm-up as strain (sheared scenes); default 0.
    pub warmup_strain: Option<f64>,
    /// Warm-up as time; default 0.
    pub warmup_time: Option<f64>,
    /// "fixed" (default): Δt = `dt` every step; "adaptive": Δt_n = min(dt, max_approach / v_max).
    pub stepping: Option<String>,
    /// Adaptive stepping only: the largest distance, in σ, that any touching pair may approach
    /// in one step (default 0.005).
    pub max_approach: Option<f64>,
}

/// `[solver]`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolverScene {
    /// Relative tolerance of the "quad" norm (default 1e-4; see docs/performance.md).
    pub tolerance: Option<f64>,
    /// Maximum Gauss–Seidel sweeps per step (default 5000).
    pub max_sweeps: Option<u64>,
    /// Relaxation factor ω ∈ (0, 2) (default 1).
    pub relaxation: Option<f64>,
    /// Which pairs enter the system and with which target: "overlap" or "predictive"
    /// (see [`Activation`]).
    pub activation: Option<String>,
}

/// `[record]`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecordScene {
    /// Output path (the CLI's `--out` overrides it).
    pub path: Option<String>,
    /// MCAP chunk size in bytes.
    pub chunk_size: Option<u64>,
    /// zstd compression level.
    pub compression_level: Option<i32>,
    /// Flush (close a chunk) at least every this many steps.
    pub flush_every_steps: Option<u64>,
    /// Flush at least every this many wall-clock seconds.
    pub flush_interval_seconds: Option<f64>,
}

/// The grain size distribution.
#[derive(Clone, Debug, PartialEq)]
pub enum SizeDistribution {
    /// All diameters equal.
    Monodisperse,
    /// Two sizes with diameter ratio `ratio` and number fraction `large_fraction` of large grains.
    Bidisperse {
        /// Large/small diameter ratio.
        ratio: f64,
        /// Number fraction of large grains.
        large_fraction: f64,
    },
    /// Diameters uniform in [1 − w, 1 + w] before rescaling to mean 1.
    Polydisperse {
        /// Half-width w.
        width: f64,
    },
}

impl SizeDistribution {
    /// Highest packing fraction the initial-configuration generator reaches for this distribution.
    pub fn generator_limit(&self) -> f64 {
        // Random close packing of disks is ν ≈ 0.84; the compression protocol of
        // `packing` reaches it (N = 1000 bidisperse 1.4 at ν = 0.84 takes ~17 s in release)
        // but jams just above (0.842 fails).
        match self {
            SizeDistribution::Monodisperse
            | SizeDistribution::Bidisperse { .. }
            | SizeDistribution::Polydisperse { .. } => 0.84,
        }
    }

    /// Short text as recorded in the header, e.g. `bidisperse(ratio=1.4,large_fraction=0.5)`.
    pub fn describe(&self) -> String {
        match self {
            SizeDistribution::Monodisperse => "monodisperse".to_string(),
            SizeDistribution::Bidisperse {
                ratio,
                large_fraction,
            } => format!("bidisperse(ratio={ratio},large_fraction={large_fraction})"),
            SizeDistribution::Polydisperse { width } => format!("polydisperse(width={width})"),
        }
    }
}

/// Recording options (mirrors the format's writer options; `None` = the format's default).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordOptions {
    /// Output path from the scene.
    pub path: Option<String>,
    /// MCAP chunk size in bytes.
    pub chunk_size: Option<u64>,
    /// zstd compression level.
    pub compression_level: Option<i32>,
    /// Flush at least every this many steps.
    pub flush_every_steps: Option<u64>,
    /// Flush at least every this many seconds.
    pub flush_interval_seconds: Option<f64>,
}

/// Which pairs enter the contact system of a step, and the complementarity target of each
/// (docs/simulator.md, "Time stepping").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// Pairs with mid-step gap g_m ≤ 0 only, velocity law u⁺ + e·min(u⁻, 0) ≥ 0 ⊥ P ≥ 0
    /// (the law of every recording made before the option existed).
    Overlap,
    /// Also pairs with g_m > 0 within a margin that covers every pair able to touch before
    /// the end of the step: a pair whose free flight reaches contact (g_m + Δt/2 · u⁻ ≤ 0)
    /// gets Newton's law u⁺ ≥ −e u⁻, any other g_m > 0 pair the end-of-step gap condition
    /// g_m + Δt/2 · u⁺ ≥ 0; overlapping pairs keep the overlap law.
    Predictive,
}

impl Activation {
    /// The scene-file spelling.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Overlap => "overlap",
            Activation::Predictive => "predictive",
        }
    }
}

/// How the time step is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stepping {
    /// Δt = the scene's dt every step, t_n = n·Δt computed from the index.
    Fixed,
    /// Δt_n = min(dt, max_approach / v_max(state n)), t_{n+1} = t_n + Δt_n accumulated, the
    /// last step shortened to end exactly at the run's end time.
    Adaptive {
        /// Largest approach of a touching pair in one step, in σ.
        max_approach: f64,
    },
}

/// Solver settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverSettings {
    /// Relative tolerance of the convergence norm.
    pub tolerance: f64,
    /// Maximum sweeps per step.
    pub max_sweeps: u32,
    /// Relaxation factor ω.
    pub relaxation: f64,
    /// Contact activation law.
    pub activation: Activation,
}

/// Default of `solver.activation`.
pub const DEFAULT_ACTIVATION: Activation = Activation::Overlap;

/// Default of `time.max_approach` (adaptive stepping), in σ.
pub const DEFAULT_MAX_APPROACH: f64 = 0.005;

/// Name of the convergence norm (see `docs/simulator.md`).
pub const NORM_NAME: &str = "quad";

/// Every parameter as the simulator runs it: defaults filled in, diameters drawn and rescaled.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedScene {
    /// Diameter of each grain, in σ (mean exactly 1 up to rounding).
    pub diameter: Vec<f64>,
    /// Mass of each grain, ρ π D²/4.
    pub mass: Vec<f64>,
    /// Box length along x (flow).
    pub box_x: f64,
    /// Box length along y (gradient).
    pub box_y: f64,
    /// Realised packing fraction Σ π D²/4 / (L_x L_y).
    pub packing_fraction: f64,
    /// Restitution e.
    pub restitution: f64,
    /// Shear rate γ̇ (0 = no Lees–Edwards).
    pub shear_rate: f64,
    /// Time step Δt in time units (the largest step when stepping is adaptive).
    pub dt: f64,
    /// Fixed or adaptive time step.
    pub stepping: Stepping,
    /// Time at which the run ends: `total_steps · dt` for fixed steps (for information; the
    /// fixed-step run ends at step `total_steps`), the run length for adaptive steps.
    pub end_time: f64,
    /// Seed.
    pub seed: u64,
    /// Steps after the initial state (fixed stepping; 0 with adaptive stepping, whose step
    /// count is known only at the end).
    pub total_steps: u64,
    /// Steps before this index are warm-up.
    pub warmup_steps: u64,
    /// Areal density ρ.
    pub areal_density: f64,
    /// The size distribution.
    pub distribution: SizeDistribution,
    /// Initial granular temperature ⟨|δv|²⟩.
    pub initial_temperature: f64,
    /// Solver settings.
    pub solver: SolverSettings,
    /// Recording options.
    pub record: RecordOptions,
}

impl ResolvedScene {
    /// Number of grains.
    pub fn grain_count(&self) -> usize {
        self.diameter.len()
    }
    /// Largest diameter.
    pub fn max_diameter(&self) -> f64 {
        self.diameter.iter().copied().fold(0.0, f64::max)
    }
}

/// A scene error: unreadable TOML, or a field outside its allowed range.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The TOML did not parse or had an unknown key / wrong type.
    #[error("scene file is not valid: {0}")]
    Parse(String),
    /// A field was invalid.
    #[error("scene field `{field}` = {value} is invalid: {allowed}")]
    Invalid {
        /// Dotted field name, e.g. `flow.restitution`.
        field: &'static str,
        /// The offending value as text.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A required field is missing.
    #[error("scene field `{0}` is required")]
    Missing(&'static str),
}

fn invalid(
    field: &'static str,
    value: impl fmt::Display,
    allowed: impl Into<String>,
) -> SceneError {
    SceneError::Invalid {
        field,
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

fn finite(field: &'static str, v: f64) -> Result<f64, SceneError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(field, v, "must be a finite number"))
    }
}

/// `lo < v` (open) or `lo ≤ v` (closed) and `v ≤ hi`.
fn range(
    field: &'static str,
    v: f64,
    lo: f64,
    lo_open: bool,
    hi: f64,
    hi_open: bool,
) -> Result<f64, SceneError> {
    let v = finite(field, v)?;
    let lo_ok = if lo_open { v > lo } else { v >= lo };
    let hi_ok = if hi_open { v < hi } else { v <= hi };
    if lo_ok && hi_ok {
        Ok(v)
    } else {
        let l = if lo_open { '(' } else { '[' };
        let h = if hi_open { ')' } else { ']' };
        let hi_s = if hi.is_infinite() {
            "∞".to_string()
        } else {
            hi.to_string()
        };
        Err(invalid(
            field,
            v,
            format!("allowed range {l}{lo}, {hi_s}{h}"),
        ))
    }
}

impl Scene {
    /// Parses a scene from TOML text (unknown keys are rejected).
    pub fn from_toml(text: &str) -> Result<Scene, SceneError> {
        toml::from_str(text).map_err(|e| SceneError::Parse(e.to_string()))
    }

    /// Validates every field and resolves defaults, the diameters and the box.
    pub fn resolve(&self) -> Result<ResolvedScene, SceneError> {
        let g = &self.grains;
        let count = g.count.ok_or(SceneError::Missing("grains.count"))?;
        if count == 0 || count > 10_000_000 {
            return Err(invalid(
                "grains.count",
                count,
                "allowed range [1, 10000000]",
            ));
        }
        let n = count as usize;
        let dist_name = g.distribution.as_deref().unwrap_or("bidisperse");
        let only = |field: &'static str, given: bool, kind: &str| -> Result<(), SceneError> {
            if given {
                Err(invalid(
                    field,
                    "(given)",
                    format!("only applies to distribution \"{kind}\", not \"{dist_name}\""),
                ))
            } else {
                Ok(())
            }
        };
        let distribution = match dist_name {
            "monodisperse" => {
                only(
                    "grains.diameter_ratio",
                    g.diameter_ratio.is_some(),
                    "bidisperse",
                )?;
                only(
                    "grains.large_fraction",
                    g.large_fraction.is_some(),
                    "bidisperse",
                )?;
                only(
                    "grains.polydispersity",
                    g.polydispersity.is_some(),
                    "polydisperse",
                )?;
                SizeDistribution::Monodisperse
            }
            "bidisperse" => {
                only(
                    "grains.polydispersity",
                    g.polydispersity.is_some(),
                    "polydisperse",
                )?;
                let ratio = range(
                    "grains.diameter_ratio",
                    g.diameter_ratio.unwrap_or(1.4),
                    1.0,
                    false,
                    10.0,
                    false,
                )?;
                let large_fraction = range(
                    "grains.large_fraction",
                    g.large_fraction.unwrap_or(0.5),
                    0.0,
                    false,
                    1.0,
                    false,
                )?;
                SizeDistribution::Bidisperse {
                    ratio,
                    large_fraction,
                }
            }
            "polydisperse" => {
                only(
                    "grains.diameter_ratio",
                    g.diameter_ratio.is_some(),
                    "bidisperse",
                )?;
                only(
                    "grains.large_fraction",
                    g.large_fraction.is_some(),
                    "bidisperse",
                )?;
                let width = range(
                    "grains.polydispersity",
                    g.polydispersity.unwrap_or(0.2),
                    0.0,
                    false,
                    0.9,
                    false,
                )?;
                SizeDistribution::Polydisperse { width }
            }
            other => {
                return Err(invalid(
                    "grains.distribution",
                    format!("\"{other}\""),
                    "one of \"monodisperse\", \"bidisperse\", \"polydisperse\"",
                ));
            }
        };
        let areal_density = range(
            "grains.areal_density",
            g.areal_density.unwrap_or(1.0),
            0.0,
            true,
            f64::INFINITY,
            true,
        )?;
        let seed = self.seed.unwrap_or(1);

        let f = &self.flow;
        let nu = f
            .packing_fraction
            .ok_or(SceneError::Missing("flow.packing_fraction"))?;
        let limit = distribution.generator_limit();
        let nu = range("flow.packing_fraction", nu, 0.0, true, limit, false).map_err(|_| {
            invalid(
                "flow.packing_fraction",
                nu,
                format!(
                    "allowed range (0, {limit}]: {limit} is the highest packing fraction the initial-configuration generator reaches for a {} size distribution",
                    distribution.describe()
                ),
            )
        })?;
        let e = f
            .restitution
            .ok_or(SceneError::Missing("flow.restitution"))?;
        let restitution = range("flow.restitution", e, 0.0, false, 1.0, false)?;
        let shear_rate = range(
            "flow.shear_rate",
            f.shear_rate.unwrap_or(1.0),
            0.0,
            false,
            1e12,
            false,
        )?;
        let initial_temperature = range(
            "flow.initial_temperature",
            f.initial_temperature.unwrap_or(0.0),
            0.0,
            false,
            f64::INFINITY,
            true,
        )?;
        let aspect = range(
            "flow.aspect_ratio",
            f.aspect_ratio.unwrap_or(1.0),
            0.01,
            false,
            100.0,
            false,
        )?;
        let sheared = shear_rate > 0.0;

        let t = &self.time;
        let dt_given = range("time.dt", t.dt.unwrap_or(1e-3), 0.0, true, 1.0, false)?;
        let dt = if sheared {
            dt_given / shear_rate
        } else {
            dt_given
        };
        // Run length, in steps.
        let steps_of = |field: &'static str, v: f64, per_step: f64| -> Result<u64, SceneError> {
            let v = range(field, v, 0.0, false, f64::INFINITY, true)?;
            let s = (v / per_step).round();
            if s > 1e15 {
                return Err(invalid(field, v, "run too long (more than 1e15 steps)"));
            }
            Ok(s as u64)
        };
        let (total_steps, warmup_steps) = if sheared {
            if t.duration.is_some() && t.strain.is_some() {
                return Err(invalid(
                    "time.duration",
                    t.duration.unwrap_or_default(),
                    "give either time.strain or time.duration, not both",
                ));
            }
            if t.warmup_time.is_some() && t.warmup_strain.is_some() {
                return Err(invalid(
                    "time.warmup_time",
                    t.warmup_time.unwrap_or_default(),
                    "give either time.warmup_strain or time.warmup_time, not both",
                ));
            }
            let total = match (t.strain, t.duration) {
                (Some(s), _) => steps_of("time.strain", s, dt_given)?,
                (None, Some(d)) => steps_of("time.duration", d, dt)?,
                (None, None) => return Err(SceneError::Missing("time.strain")),
            };
            let warm = match (t.warmup_strain, t.warmup_time) {
                (Some(s), _) => steps_of("time.warmup_strain", s, dt_given)?,
                (None, Some(d)) => steps_of("time.warmup_time", d, dt)?,
                (None, None) => 0,
            };
            (total, warm)
        } else {
            if let Some(s) = t.strain {
                return Err(invalid(
                    "time.strain",
                    s,
                    "a scene with flow.shear_rate = 0 gives its length as time.duration",
                ));
            }
            if let Some(s) = t.warmup_strain {
                return Err(invalid(
                    "time.warmup_strain",
                    s,
                    "a scene with flow.shear_rate = 0 gives its warm-up as time.warmup_time",
                ));
            }
            let total = steps_of(
                "time.duration",
                t.duration.ok_or(SceneError::Missing("time.duration"))?,
                dt,
            )?;
            let warm = steps_of("time.warmup_time", t.warmup_time.unwrap_or(0.0), dt)?;
            (total, warm)
        };
        let stepping = match t.stepping.as_deref().unwrap_or("fixed") {
            "fixed" => {
                if let Some(c) = t.max_approach {
                    return Err(invalid(
                        "time.max_approach",
                        c,
                        "only applies to time.stepping = \"adaptive\"",
                    ));
                }
                Stepping::Fixed
            }
            "adaptive" => Stepping::Adaptive {
                max_approach: range(
                    "time.max_approach",
                    t.max_approach.unwrap_or(DEFAULT_MAX_APPROACH),
                    0.0,
                    true,
                    0.5,
                    false,
                )?,
            },
            other => {
                return Err(invalid(
                    "time.stepping",
                    format!("\"{other}\""),
                    "one of \"fixed\", \"adaptive\"",
                ));
            }
        };
        // The run's end time: from the step count for fixed steps, from the length as given
        // (strain / γ̇ or duration) for adaptive ones.
        // The fields that name the run's length and warm-up in errors, with their values.
        let (length_field, warmup_field) = if sheared {
            ("time.strain", "time.warmup_strain")
        } else {
            ("time.duration", "time.warmup_time")
        };
        let length_given = t.strain.or(t.duration).unwrap_or_default();
        let warmup_given = t.warmup_strain.or(t.warmup_time).unwrap_or_default();
        let end_time = match stepping {
            Stepping::Fixed => total_steps as f64 * dt,
            Stepping::Adaptive { .. } => {
                if warmup_steps > 0 {
                    return Err(invalid(
                        warmup_field,
                        warmup_given,
                        "must be 0 with time.stepping = \"adaptive\" (the step index where the \
                         warm-up ends is not known before the run; cut the analysis with \
                         `grainflow analyze --strain G0..` instead)",
                    ));
                }
                match (sheared, t.strain, t.duration) {
                    (true, Some(s), _) => s / shear_rate,
                    (_, _, Some(d)) => d,
                    _ => 0.0,
                }
            }
        };
        let total_steps = match stepping {
            Stepping::Fixed => total_steps,
            Stepping::Adaptive { .. } => 0,
        };
        if end_time <= 0.0 {
            return Err(invalid(
                length_field,
                length_given,
                "the run must be at least one time step long",
            ));
        }
        if warmup_steps > total_steps {
            return Err(invalid(
                warmup_field,
                warmup_given,
                "warm-up must not be longer than the run",
            ));
        }

        let s = &self.solver;
        let tolerance = range(
            "solver.tolerance",
            s.tolerance.unwrap_or(1e-4),
            0.0,
            true,
            1.0,
            true,
        )?;
        let max_sweeps = s.max_sweeps.unwrap_or(5000);
        if max_sweeps == 0 || max_sweeps > 10_000_000 {
            return Err(invalid(
                "solver.max_sweeps",
                max_sweeps,
                "allowed range [1, 10000000]",
            ));
        }
        let relaxation = range(
            "solver.relaxation",
            s.relaxation.unwrap_or(1.0),
            0.0,
            true,
            2.0,
            true,
        )?;
        let activation = match s.activation.as_deref() {
            None => DEFAULT_ACTIVATION,
            Some("overlap") => Activation::Overlap,
            Some("predictive") => Activation::Predictive,
            Some(other) => {
                return Err(invalid(
                    "solver.activation",
                    format!("\"{other}\""),
                    "one of \"overlap\", \"predictive\"",
                ));
            }
        };

        let r = &self.record;
        if let Some(c) = r.chunk_size
            && c == 0
        {
            return Err(invalid("record.chunk_size", c, "must be at least 1 byte"));
        }
        // The writer knows zstd levels 1 (fastest) to 22 (smallest) and 0 for uncompressed
        // chunks; zstd's negative "fast" levels are not available through MCAP.
        if let Some(l) = r.compression_level
            && !(0..=22).contains(&l)
        {
            return Err(invalid(
                "record.compression_level",
                l,
                "allowed range [0, 22] (0 = uncompressed chunks, 1 = fastest zstd, 22 = smallest)",
            ));
        }
        if let Some(f) = r.flush_every_steps
            && f == 0
        {
            return Err(invalid(
                "record.flush_every_steps",
                f,
                "must be at least 1 step",
            ));
        }
        if let Some(fi) = r.flush_interval_seconds {
            range(
                "record.flush_interval_seconds",
                fi,
                0.0,
                true,
                f64::INFINITY,
                true,
            )?;
        }

        let diameter = diameters(&distribution, n, seed);
        let mass: Vec<f64> = diameter
            .iter()
            .map(|d| areal_density * std::f64::consts::PI * d * d / 4.0)
            .collect();
        let grain_area: f64 = diameter
            .iter()
            .map(|d| std::f64::consts::PI * d * d / 4.0)
            .sum();
        let area = grain_area / nu;
        let box_y = (area / aspect).sqrt();
        let box_x = aspect * box_y;
        let dmax = diameter.iter().copied().fold(0.0, f64::max);
        if box_x.min(box_y) < 3.0 * dmax {
            return Err(invalid(
                "grains.count",
                count,
                format!(
                    "too few grains: the box ({box_x:.3} × {box_y:.3} σ) must be at least 3 largest diameters ({:.3} σ) wide in both directions",
                    3.0 * dmax
                ),
            ));
        }
        Ok(ResolvedScene {
            diameter,
            mass,
            box_x,
            box_y,
            packing_fraction: grain_area / (box_x * box_y),
            restitution,
            shear_rate,
            dt,
            stepping,
            end_time,
            seed,
            total_steps,
            warmup_steps,
            areal_density,
            distribution,
            initial_temperature,
            solver: SolverSettings {
                tolerance,
                max_sweeps: max_sweeps as u32,
                relaxation,
                activation,
            },
            record: RecordOptions {
                path: r.path.clone(),
                chunk_size: r.chunk_size,
                compression_level: r.compression_level,
                flush_every_steps: r.flush_every_steps,
                flush_interval_seconds: r.flush_interval_seconds,
            },
        })
    }
}

/// Diameters for `n` grains, rescaled so that their number-weighted mean is 1.
fn diameters(dist: &SizeDistribution, n: usize, seed: u64) -> Vec<f64> {
    let mut d: Vec<f64> = match *dist {
        SizeDistribution::Monodisperse => vec![1.0; n],
        SizeDistribution::Bidisperse {
            ratio,
            large_fraction,
        } => {
            let n_large = ((n as f64) * large_fraction).round() as usize;
            (0..n)
                .map(|i| if i < n - n_large { 1.0 } else { ratio })
                .collect()
        }
        SizeDistribution::Polydisperse { width } => {
            let mut rng = Rng::new(seed, STREAM_SIZES);
            (0..n)
                .map(|_| 1.0 - width + 2.0 * width * rng.uniform())
                .collect()
        }
    };
    let mean = d.iter().sum::<f64>() / n as f64;
    for x in &mut d {
        *x /= mean;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> String {
        "[grains]\ncount = 100\n[flow]\npacking_fraction = 0.5\nrestitution = 0.5\n[time]\nstrain = 1.0\n".to_string()
    }

    fn err_of(text: &str) -> String {
        Scene::from_toml(text)
            .and_then(|s| s.resolve())
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn default_scene_resolves() {
        let s = Scene::from_toml(DEFAULT_SCENE).unwrap().resolve().unwrap();
        assert_eq!(s.grain_count(), 500);
        let mean = s.diameter.iter().sum::<f64>() / 500.0;
        assert!((mean - 1.0).abs() < 1e-12);
        // Bidisperse 1.4: D_small = 1/1.2.
        assert!((s.diameter[0] - 1.0 / 1.2).abs() < 1e-12);
        assert!((s.diameter[499] - 1.4 / 1.2).abs() < 1e-12);
    }

    #[test]
    fn defaults_and_units() {
        let s = Scene::from_toml(&base()).unwrap().resolve().unwrap();
        assert_eq!(s.shear_rate, 1.0);
        assert_eq!(s.dt, 1e-3);
        assert_eq!(s.total_steps, 1000);
        assert!((s.packing_fraction - 0.5).abs() < 1e-14);
        let s2 = Scene::from_toml(
            &base().replace("restitution = 0.5", "restitution = 0.5\nshear_rate = 4.0"),
        )
        .unwrap()
        .resolve()
        .unwrap();
        assert_eq!(s2.dt, 2.5e-4);
        assert_eq!(s2.total_steps, 1000);
    }

    #[test]
    fn bad_fields_are_named() {
        let cases = [
            (
                "packing_fraction = 0.5",
                "packing_fraction = 0.0",
                "flow.packing_fraction",
            ),
            (
                "packing_fraction = 0.5",
                "packing_fraction = 0.9",
                "0.84 is the highest",
            ),
            ("restitution = 0.5", "restitution = 1.5", "flow.restitution"),
            ("restitution = 0.5", "restitution = -0.1", "[0, 1]"),
            ("restitution = 0.5", "restitution = nan", "finite"),
            ("count = 100", "count = 0", "grains.count"),
            (
                "count = 100",
                "count = 100\ndistribution = \"trimodal\"",
                "grains.distribution",
            ),
            ("strain = 1.0", "strain = 1.0\ndt = 0.0", "time.dt"),
            ("strain = 1.0", "strain = 1.0\ndt = -1e-3", "time.dt"),
            ("strain = 1.0", "strain = inf", "time.strain"),
            ("count = 100", "count = 100\ncolour = 3", "colour"),
            ("count = 100", "count = 2", "too few grains"),
            (
                "count = 100",
                "count = 100\ndistribution = \"monodisperse\"\ndiameter_ratio = 2.0",
                "grains.diameter_ratio",
            ),
            (
                "strain = 1.0",
                "strain = 1.0\n[solver]\nactivation = \"sometimes\"",
                "solver.activation",
            ),
            (
                "strain = 1.0",
                "strain = 1.0\n[solver]\nactivation = \"sometimes\"",
                "one of \"overlap\", \"predictive\"",
            ),
            (
                "strain = 1.0",
                "strain = 1.0\nstepping = \"variable\"",
                "time.stepping",
            ),
            (
                "strain = 1.0",
                "strain = 1.0\nmax_approach = 0.01",
                "time.max_approach",
            ),
            (
                "strain = 1.0",
                "strain = 1.0\nstepping = \"adaptive\"\nmax_approach = 0.0",
                "time.max_approach",
            ),
            (
                "strain = 1.0",
                "strain = 1.0\nstepping = \"adaptive\"\nwarmup_strain = 0.5",
                "time.warmup_strain",
            ),
            // A negative level used to pass and store uncompressed chunks silently.
            (
                "strain = 1.0",
                "strain = 1.0\n[record]\ncompression_level = -1",
                "record.compression_level",
            ),
            (
                "strain = 1.0",
                "strain = 1.0\n[record]\ncompression_level = -1",
                "[0, 22]",
            ),
            (
                "strain = 1.0",
                "strain = 1.0\n[record]\nflush_every_steps = 0",
                "record.flush_every_steps",
            ),
        ];
        for (from, to, expect) in cases {
            let msg = err_of(&base().replace(from, to));
            assert!(
                msg.contains(expect),
                "{to:?}: message {msg:?} does not mention {expect:?}"
            );
        }
        assert!(err_of("[grains]\ncount = 10\n").contains("flow.packing_fraction"));
    }

    #[test]
    fn activation_and_stepping_resolve() {
        let s = Scene::from_toml(&base()).unwrap().resolve().unwrap();
        assert_eq!(s.solver.activation, DEFAULT_ACTIVATION);
        assert_eq!(s.stepping, Stepping::Fixed);
        assert_eq!(s.end_time, 1.0);
        let text = base().replace(
            "strain = 1.0",
            "strain = 2.0\nstepping = \"adaptive\"\n[solver]\nactivation = \"predictive\"",
        );
        let s = Scene::from_toml(&text).unwrap().resolve().unwrap();
        assert_eq!(s.solver.activation, Activation::Predictive);
        assert_eq!(
            s.stepping,
            Stepping::Adaptive {
                max_approach: DEFAULT_MAX_APPROACH
            }
        );
        assert_eq!((s.end_time, s.total_steps), (2.0, 0));
    }

    #[test]
    fn unsheared_scene_uses_time() {
        let text = "[grains]\ncount = 100\ndistribution = \"monodisperse\"\n[flow]\npacking_fraction = 0.3\nrestitution = 1.0\nshear_rate = 0.0\ninitial_temperature = 1.0\n[time]\ndt = 2e-3\nduration = 1.0\n";
        let s = Scene::from_toml(text).unwrap().resolve().unwrap();
        assert_eq!(s.total_steps, 500);
        assert!(err_of(&text.replace("duration", "strain")).contains("time.strain"));
    }
}
