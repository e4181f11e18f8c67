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

pub use crate::packing::Placement;
use crate::rng::Rng;
use crate::solver::RelaxationRule;

pub mod field;

/// Scene text the CLI runs when no scene file is given (N = 500, ν = 0.8, e = 0.5, 3 strain).
pub const DEFAULT_SCENE: &str = include_str!("default_scene.toml");

/// Random stream used for the polydisperse size draw.
const STREAM_SIZES: u64 = 3;

/// A scene as written in TOML (every field optional except where noted; unknown keys rejected).
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Seed of the random initial configuration ([`field::SEED`]).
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
    /// Number of grains N ([`field::COUNT`], required).
    pub count: Option<u64>,
    /// The size distribution ([`field::DISTRIBUTION`]).
    pub distribution: Option<String>,
    /// Bidisperse: large/small diameter ratio ([`field::DIAMETER_RATIO`]).
    pub diameter_ratio: Option<f64>,
    /// Bidisperse: number fraction of large grains ([`field::LARGE_FRACTION`]).
    pub large_fraction: Option<f64>,
    /// Polydisperse: half-width w, diameters uniform in [1 − w, 1 + w] before rescaling
    /// ([`field::POLYDISPERSITY`]).
    pub polydispersity: Option<f64>,
    /// Areal mass density ρ ([`field::AREAL_DENSITY`]).
    pub areal_density: Option<f64>,
    /// How the initial positions are placed before their overlaps are removed:
    /// "stratified" or "uniform" ([`field::PLACEMENT`], [`Placement`]).
    pub placement: Option<String>,
}

/// `[flow]`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FlowScene {
    /// Packing fraction ν ([`field::PACKING_FRACTION`], required).
    pub packing_fraction: Option<f64>,
    /// Normal restitution coefficient e ([`field::RESTITUTION`], required).
    pub restitution: Option<f64>,
    /// Shear rate γ̇ ([`field::SHEAR_RATE`]); 0 means a plain periodic box.
    pub shear_rate: Option<f64>,
    /// Initial granular temperature T₀ = ⟨|δv|²⟩ (both components, [`field::INITIAL_TEMPERATURE`]).
    pub initial_temperature: Option<f64>,
    /// Box aspect ratio L_x/L_y ([`field::ASPECT_RATIO`]).
    pub aspect_ratio: Option<f64>,
}

/// `[time]`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeScene {
    /// Δt·γ̇ when sheared, Δt otherwise ([`field::DT`]).
    pub dt: Option<f64>,
    /// Run length as total strain γ̇ t (sheared scenes).
    pub strain: Option<f64>,
    /// Run length as time.
    pub duration: Option<f64>,
    /// Warm-up as strain (sheared scenes, [`field::WARMUP_STRAIN`]).
    pub warmup_strain: Option<f64>,
    /// Warm-up as time ([`field::WARMUP_TIME`]).
    pub warmup_time: Option<f64>,
    /// "fixed": Δt = `dt` every step; "adaptive": Δt_n = min(dt, max_approach / v_max)
    /// ([`field::STEPPING`]). Absent: fixed, except adaptive for elastic grains (e = 1) under
    /// shear, which heat without bound ([`default_stepping`]).
    pub stepping: Option<String>,
    /// Adaptive stepping only: the largest distance, in σ, that any touching pair may approach
    /// in one step ([`field::MAX_APPROACH`]).
    pub max_approach: Option<f64>,
}

/// `[solver]`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolverScene {
    /// Relative tolerance of the "quad" norm ([`field::TOLERANCE`]; see docs/performance.md).
    pub tolerance: Option<f64>,
    /// Maximum Gauss–Seidel sweeps per step ([`field::MAX_SWEEPS`]).
    pub max_sweeps: Option<u64>,
    /// Relaxation factor ω ([`field::RELAXATION`]).
    pub relaxation: Option<f64>,
    /// "fixed" (ω = `relaxation`) or "adaptive" ([`field::RELAXATION_RULE`]).
    pub relaxation_rule: Option<String>,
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
    /// "compact" or "full" ([`field::ENCODING`]); resolved scenes always hold it.
    pub encoding: Option<String>,
    /// Compact recordings: a key frame (a new chunk) at least every this many steps.
    pub key_frame_interval: Option<u64>,
}

impl RecordScene {
    /// How the recording stores its steps (the format's default if unset).
    pub fn encoding(&self) -> grainflow_format::Encoding {
        grainflow_format::Encoding::ALL
            .into_iter()
            .find(|e| Some(e.name()) == self.encoding.as_deref())
            .unwrap_or_default()
    }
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

    /// The class of each grain for [`crate::packing::random_configuration`]: grains of one
    /// class are interchangeable, their diameters drawn independently of their index. The
    /// diameters of [`diameters`] are all alike (monodisperse), i.i.d. (polydisperse), or
    /// assigned by index (bidisperse: small first), so bidisperse grains have one class per
    /// size and the others one class in all.
    pub fn exchange_classes(&self, diameter: &[f64]) -> Vec<u64> {
        match self {
            SizeDistribution::Monodisperse | SizeDistribution::Polydisperse { .. } => {
                vec![0; diameter.len()]
            }
            SizeDistribution::Bidisperse { .. } => diameter.iter().map(|d| d.to_bits()).collect(),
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
    /// Relaxation factor ω (the fixed rule's; 1 with the adaptive rule, where ω starts).
    pub relaxation: f64,
    /// How ω is chosen.
    pub relaxation_rule: RelaxationRule,
    /// Contact activation law.
    pub activation: Activation,
}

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
    /// How the initial positions were placed.
    pub placement: Placement,
    /// Initial granular temperature ⟨|δv|²⟩.
    pub initial_temperature: f64,
    /// Solver settings.
    pub solver: SolverSettings,
    /// Recording options.
    pub record: RecordScene,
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
    /// A `--set KEY=VALUE` override could not be applied.
    #[error("--set {set:?}: {what}")]
    Override {
        /// The override as given.
        set: String,
        /// What is wrong with it.
        what: String,
    },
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

/// Applies `KEY=VALUE` overrides (`flow.restitution=0.5`, `time.stepping=adaptive`) to the scene
/// text `text` and returns the new text, for sweeps over a template scene. VALUE is a TOML value
/// (`0.5`, `"adaptive"`, `true`); anything that does not parse as one is taken as a string. The
/// keys are checked when the result is parsed (unknown keys are rejected there, by name). The
/// returned text is re-serialised, without the template's comments.
pub fn with_overrides(text: &str, sets: &[String]) -> Result<String, SceneError> {
    if sets.is_empty() {
        return Ok(text.to_owned());
    }
    let mut doc: toml::Table =
        toml::from_str(text).map_err(|e| SceneError::Parse(e.to_string()))?;
    for set in sets {
        let bad = |what: String| SceneError::Override {
            set: set.clone(),
            what,
        };
        let (key, value) = set
            .split_once('=')
            .ok_or_else(|| bad("expected KEY=VALUE, e.g. flow.restitution=0.5".into()))?;
        let key = key.trim();
        let value = value.trim();
        let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_owned()));
        let path: Vec<&str> = key.split('.').collect();
        if path.iter().any(|p| p.is_empty()) {
            return Err(bad(format!(
                "{key:?} is not a dotted key like flow.restitution"
            )));
        }
        let (last, tables) = path.split_last().expect("split gives at least one part");
        let mut table = &mut doc;
        for (k, part) in tables.iter().enumerate() {
            let entry = table
                .entry((*part).to_owned())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| {
                bad(format!(
                    "{} is a value, not a table",
                    tables[..=k].join(".")
                ))
            })?;
        }
        table.insert((*last).to_owned(), parsed);
    }
    toml::to_string(&doc).map_err(|e| SceneError::Parse(e.to_string()))
}

impl Scene {
    /// Parses a scene from TOML text (unknown keys are rejected).
    pub fn from_toml(text: &str) -> Result<Scene, SceneError> {
        toml::from_str(text).map_err(|e| SceneError::Parse(e.to_string()))
    }

    /// Validates every field and resolves defaults, the diameters and the box: one function per
    /// TOML section, each field through its entry in [`field`].
    pub fn resolve(&self) -> Result<ResolvedScene, SceneError> {
        let Scene {
            seed,
            grains,
            flow,
            time,
            solver,
            record,
        } = self;
        let seed = field::SEED.resolve(*seed)?;
        let grains = resolve_grains(grains)?;
        let flow = resolve_flow(flow, &grains.distribution)?;
        let time = resolve_time(time, flow.shear_rate, flow.restitution)?;
        let solver = resolve_solver(solver)?;
        let record = resolve_record(record)?;

        let n = grains.count as usize;
        let diameter = diameters(&grains.distribution, n, seed);
        let mass: Vec<f64> = diameter
            .iter()
            .map(|d| grains.areal_density * std::f64::consts::PI * d * d / 4.0)
            .collect();
        let grain_area: f64 = diameter
            .iter()
            .map(|d| std::f64::consts::PI * d * d / 4.0)
            .sum();
        let area = grain_area / flow.packing_fraction;
        let box_y = (area / flow.aspect_ratio).sqrt();
        let box_x = flow.aspect_ratio * box_y;
        let dmax = diameter.iter().copied().fold(0.0, f64::max);
        if box_x.min(box_y) < 3.0 * dmax {
            return Err(invalid(
                field::COUNT.key,
                grains.count,
                format!(
                    "too few grains: the box ({box_x:.3} × {box_y:.3} σ) must be at least 3 largest diameters ({:.3} σ) wide in both directions",
                    3.0 * dmax
                ),
            ));
        }
        let Time {
            dt,
            stepping,
            end_time,
            total_steps,
            warmup_steps,
        } = time;
        Ok(ResolvedScene {
            diameter,
            mass,
            box_x,
            box_y,
            packing_fraction: grain_area / (box_x * box_y),
            restitution: flow.restitution,
            shear_rate: flow.shear_rate,
            dt,
            stepping,
            end_time,
            seed,
            total_steps,
            warmup_steps,
            areal_density: grains.areal_density,
            distribution: grains.distribution,
            placement: grains.placement,
            initial_temperature: flow.initial_temperature,
            solver,
            record,
        })
    }
}

/// `[grains]`, resolved.
struct Grains {
    count: u64,
    distribution: SizeDistribution,
    areal_density: f64,
    placement: Placement,
}

fn resolve_grains(g: &GrainsScene) -> Result<Grains, SceneError> {
    let GrainsScene {
        count,
        distribution,
        diameter_ratio,
        large_fraction,
        polydispersity,
        areal_density,
        placement,
    } = g;
    let count = field::COUNT.resolve(*count)?;
    let dist_name = field::DISTRIBUTION.resolve(distribution.as_deref())?;
    // A field of another distribution is an error, not silently ignored.
    let only = |f: field::Real, given: Option<f64>, kind: &str| -> Result<(), SceneError> {
        match given {
            Some(_) => Err(invalid(
                f.key,
                "(given)",
                format!("only applies to distribution \"{kind}\", not \"{dist_name}\""),
            )),
            None => Ok(()),
        }
    };
    let distribution = match dist_name {
        "monodisperse" => {
            only(field::DIAMETER_RATIO, *diameter_ratio, "bidisperse")?;
            only(field::LARGE_FRACTION, *large_fraction, "bidisperse")?;
            only(field::POLYDISPERSITY, *polydispersity, "polydisperse")?;
            SizeDistribution::Monodisperse
        }
        "bidisperse" => {
            only(field::POLYDISPERSITY, *polydispersity, "polydisperse")?;
            SizeDistribution::Bidisperse {
                ratio: field::DIAMETER_RATIO.resolve(*diameter_ratio)?,
                large_fraction: field::LARGE_FRACTION.resolve(*large_fraction)?,
            }
        }
        _ => {
            only(field::DIAMETER_RATIO, *diameter_ratio, "bidisperse")?;
            only(field::LARGE_FRACTION, *large_fraction, "bidisperse")?;
            SizeDistribution::Polydisperse {
                width: field::POLYDISPERSITY.resolve(*polydispersity)?,
            }
        }
    };
    Ok(Grains {
        count,
        distribution,
        areal_density: field::AREAL_DENSITY.resolve(*areal_density)?,
        placement: match field::PLACEMENT.resolve(placement.as_deref())? {
            "uniform" => Placement::Uniform,
            _ => Placement::Stratified,
        },
    })
}

/// `[flow]`, resolved.
struct Flow {
    packing_fraction: f64,
    restitution: f64,
    shear_rate: f64,
    initial_temperature: f64,
    aspect_ratio: f64,
}

fn resolve_flow(f: &FlowScene, distribution: &SizeDistribution) -> Result<Flow, SceneError> {
    let FlowScene {
        packing_fraction,
        restitution,
        shear_rate,
        initial_temperature,
        aspect_ratio,
    } = f;
    let nu = field::PACKING_FRACTION.resolve(*packing_fraction)?;
    let limit = distribution.generator_limit();
    if nu > limit {
        return Err(invalid(
            field::PACKING_FRACTION.key,
            nu,
            format!(
                "allowed range (0, {limit}]: {limit} is the highest packing fraction the initial-configuration generator reaches for a {} size distribution",
                distribution.describe()
            ),
        ));
    }
    Ok(Flow {
        packing_fraction: nu,
        restitution: field::RESTITUTION.resolve(*restitution)?,
        shear_rate: field::SHEAR_RATE.resolve(*shear_rate)?,
        initial_temperature: field::INITIAL_TEMPERATURE.resolve(*initial_temperature)?,
        aspect_ratio: field::ASPECT_RATIO.resolve(*aspect_ratio)?,
    })
}

/// `[time]`, resolved.
struct Time {
    dt: f64,
    stepping: Stepping,
    end_time: f64,
    total_steps: u64,
    warmup_steps: u64,
}

/// The stepping a scene gets when it does not name one: elastic grains (e = 1) under shear
/// have no steady state (no dissipation balances the shear work, δv² grows by orders of
/// magnitude within a few strain), so a fixed Δt fails after a few strain (overlaps of 0.05 σ
/// and unconverged steps at Δt·γ̇ = 10⁻³, `tests/adaptive.rs`); they step adaptively. Every
/// other scene has a steady state inside the bound at the default Δt and steps fixed (see
/// docs/simulator.md, "Time stepping").
pub fn default_stepping(shear_rate: f64, restitution: f64) -> &'static str {
    if shear_rate > 0.0 && restitution == 1.0 {
        "adaptive"
    } else {
        field::STEPPING.default
    }
}

fn resolve_time(t: &TimeScene, shear_rate: f64, restitution: f64) -> Result<Time, SceneError> {
    let TimeScene {
        dt,
        strain,
        duration,
        warmup_strain,
        warmup_time,
        stepping,
        max_approach,
    } = t;
    let sheared = shear_rate > 0.0;
    let dt_given = field::DT.resolve(*dt)?;
    let dt = if sheared {
        dt_given / shear_rate
    } else {
        dt_given
    };
    // Run length, in steps.
    let steps_of = |f: field::Real, v: f64, per_step: f64| -> Result<u64, SceneError> {
        let v = f.check(v)?;
        let s = (v / per_step).round();
        if s > 1e15 {
            return Err(invalid(f.key, v, "run too long (more than 1e15 steps)"));
        }
        Ok(s as u64)
    };
    let (total_steps, warmup_steps) = if sheared {
        if let (Some(d), Some(_)) = (duration, strain) {
            return Err(invalid(
                field::DURATION.key,
                d,
                "give either time.strain or time.duration, not both",
            ));
        }
        if let (Some(w), Some(_)) = (warmup_time, warmup_strain) {
            return Err(invalid(
                field::WARMUP_TIME.key,
                w,
                "give either time.warmup_strain or time.warmup_time, not both",
            ));
        }
        let total = match (strain, duration) {
            (Some(s), _) => steps_of(field::STRAIN, *s, dt_given)?,
            (None, Some(d)) => steps_of(field::DURATION, *d, dt)?,
            (None, None) => return Err(SceneError::Missing(field::STRAIN.key)),
        };
        let warm = match (warmup_strain, warmup_time) {
            (Some(s), _) => steps_of(field::WARMUP_STRAIN, *s, dt_given)?,
            (None, Some(d)) => steps_of(field::WARMUP_TIME, *d, dt)?,
            (None, None) => 0,
        };
        (total, warm)
    } else {
        if let Some(s) = strain {
            return Err(invalid(
                field::STRAIN.key,
                s,
                "a scene with flow.shear_rate = 0 gives its length as time.duration",
            ));
        }
        if let Some(s) = warmup_strain {
            return Err(invalid(
                field::WARMUP_STRAIN.key,
                s,
                "a scene with flow.shear_rate = 0 gives its warm-up as time.warmup_time",
            ));
        }
        let total = steps_of(field::DURATION, field::DURATION.resolve(*duration)?, dt)?;
        let warm = steps_of(
            field::WARMUP_TIME,
            field::WARMUP_TIME.resolve(*warmup_time)?,
            dt,
        )?;
        (total, warm)
    };
    let stepping_by_default = stepping.is_none();
    let stepping = match field::STEPPING.resolve(Some(
        stepping
            .as_deref()
            .unwrap_or(default_stepping(shear_rate, restitution)),
    ))? {
        "fixed" => {
            if let Some(c) = max_approach {
                return Err(invalid(
                    field::MAX_APPROACH.key,
                    c,
                    "only applies to time.stepping = \"adaptive\"",
                ));
            }
            Stepping::Fixed
        }
        _ => Stepping::Adaptive {
            max_approach: field::MAX_APPROACH.resolve(*max_approach)?,
        },
    };
    // The fields that name the run's length and warm-up in errors, with their values.
    let (length_field, warmup_field) = if sheared {
        (field::STRAIN.key, field::WARMUP_STRAIN.key)
    } else {
        (field::DURATION.key, field::WARMUP_TIME.key)
    };
    let length_given = strain.or(*duration).unwrap_or_default();
    let warmup_given = warmup_strain.or(*warmup_time).unwrap_or_default();
    // The run's end time: from the step count for fixed steps, from the length as given
    // (strain / γ̇ or duration) for adaptive ones.
    let end_time = match stepping {
        Stepping::Fixed => total_steps as f64 * dt,
        Stepping::Adaptive { .. } => {
            if warmup_steps > 0 {
                return Err(invalid(
                    warmup_field,
                    warmup_given,
                    format!(
                        "must be 0 with time.stepping = \"adaptive\"{} (the step index where \
                         the warm-up ends is not known before the run; cut the analysis with \
                         `grainflow analyze --strain G0..` instead)",
                        if stepping_by_default {
                            ", the default for e = 1 under shear (set time.stepping = \"fixed\" \
                             for fixed steps and a warm-up)"
                        } else {
                            ""
                        }
                    ),
                ));
            }
            match (sheared, strain, duration) {
                (true, Some(s), _) => s / shear_rate,
                (_, _, Some(d)) => *d,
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
    Ok(Time {
        dt,
        stepping,
        end_time,
        total_steps,
        warmup_steps,
    })
}

/// The relaxation rule a scene gets when it does not name one: the adaptive rule, which takes
/// a third of the sweeps per step in dense flow at the same observables (docs/performance.md,
/// "Fewer sweeps per step"), unless the scene gives ω (`solver.relaxation`), which only the
/// fixed rule uses. Scenes written before the adaptive rule became the default (2026-12-21)
/// and giving neither were run with the fixed rule; `--resume` continues them with the rule
/// their header records ([`crate::record::resume`]).
pub fn default_relaxation_rule(relaxation_given: bool) -> &'static str {
    if relaxation_given {
        "fixed"
    } else {
        field::RELAXATION_RULE.default
    }
}

fn resolve_solver(s: &SolverScene) -> Result<SolverSettings, SceneError> {
    let SolverScene {
        tolerance,
        max_sweeps,
        relaxation,
        relaxation_rule,
        activation,
    } = s;
    let max_sweeps = field::MAX_SWEEPS.resolve(*max_sweeps)?;
    let rule = relaxation_rule
        .as_deref()
        .unwrap_or(default_relaxation_rule(relaxation.is_some()));
    let relaxation_rule = match field::RELAXATION_RULE.resolve(Some(rule))? {
        "fixed" => RelaxationRule::Fixed,
        _ => RelaxationRule::Adaptive,
    };
    if relaxation_rule == RelaxationRule::Adaptive && relaxation.is_some() {
        return Err(invalid(
            field::RELAXATION.key,
            format!("{}", relaxation.unwrap_or_default()),
            format!(
                "not given with {} = \"adaptive\", which chooses ω itself (remove one of the two)",
                field::RELAXATION_RULE.key
            ),
        ));
    }
    Ok(SolverSettings {
        tolerance: field::TOLERANCE.resolve(*tolerance)?,
        // Bounded by 10⁷ above.
        max_sweeps: u32::try_from(max_sweeps).unwrap_or(u32::MAX),
        relaxation: field::RELAXATION.resolve(*relaxation)?,
        relaxation_rule,
        activation: match field::ACTIVATION.resolve(activation.as_deref())? {
            "overlap" => Activation::Overlap,
            _ => Activation::Predictive,
        },
    })
}

/// `[record]`, checked; unset options keep the format's defaults.
fn resolve_record(r: &RecordScene) -> Result<RecordScene, SceneError> {
    let RecordScene {
        path,
        chunk_size,
        compression_level,
        flush_every_steps,
        flush_interval_seconds,
        encoding,
        key_frame_interval,
    } = r;
    Ok(RecordScene {
        key_frame_interval: key_frame_interval
            .map(|k| field::KEY_FRAME_INTERVAL.check(k))
            .transpose()?,
        encoding: Some(field::ENCODING.resolve(encoding.as_deref())?.to_owned()),
        path: path.clone(),
        chunk_size: chunk_size.map(|c| field::CHUNK_SIZE.check(c)).transpose()?,
        compression_level: compression_level
            .map(|l| field::COMPRESSION_LEVEL.check(l).map(|_| l))
            .transpose()?,
        flush_every_steps: flush_every_steps
            .map(|f| field::FLUSH_EVERY_STEPS.check(f))
            .transpose()?,
        flush_interval_seconds: field::FLUSH_INTERVAL_SECONDS.optional(*flush_interval_seconds)?,
    })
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
        assert_eq!(s.solver.activation.name(), field::ACTIVATION.default);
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
                max_approach: field::MAX_APPROACH.default.unwrap()
            }
        );
        assert_eq!((s.end_time, s.total_steps), (2.0, 0));
    }

    #[test]
    fn elastic_shear_steps_adaptively_unless_told_otherwise() {
        let elastic = base().replace("restitution = 0.5", "restitution = 1.0");
        let s = Scene::from_toml(&elastic).unwrap().resolve().unwrap();
        assert!(
            matches!(s.stepping, Stepping::Adaptive { .. }),
            "e = 1 sheared"
        );
        let fixed = elastic.replace("strain = 1.0", "strain = 1.0\nstepping = \"fixed\"");
        let s = Scene::from_toml(&fixed).unwrap().resolve().unwrap();
        assert_eq!(s.stepping, Stepping::Fixed, "named fixed stays fixed");
        // A steady state exists: nearly elastic sheared grains and elastic grains at rest.
        let nearly = base().replace("restitution = 0.5", "restitution = 0.99");
        let s = Scene::from_toml(&nearly).unwrap().resolve().unwrap();
        assert_eq!(s.stepping, Stepping::Fixed, "e = 0.99 sheared");
        let at_rest = elastic.replace(
            "[time]\nstrain = 1.0",
            "shear_rate = 0.0\ninitial_temperature = 1.0\n[time]\nduration = 1.0",
        );
        let s = Scene::from_toml(&at_rest).unwrap().resolve().unwrap();
        assert_eq!(s.stepping, Stepping::Fixed, "e = 1 without shear");
        // A warm-up with the default adaptive steps: the error says where adaptive came from.
        let warm = elastic.replace("strain = 1.0", "strain = 1.0\nwarmup_strain = 0.5");
        let e = err_of(&warm);
        assert!(
            e.contains("time.warmup_strain") && e.contains("default for e = 1 under shear"),
            "{e}"
        );
    }

    /// The key, default and meaning cells of the docs table row naming `key`.
    fn docs_row<'a>(docs: &'a str, key: &str) -> [&'a str; 3] {
        let row = docs
            .lines()
            .filter(|l| l.starts_with("| `"))
            .find(|l| {
                l.split('|')
                    .nth(1)
                    .is_some_and(|c| c.contains(&format!("`{key}`")))
            })
            .unwrap_or_else(|| panic!("docs/simulator.md has no row for `{key}`"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        [cells[1], cells[2], cells[3]]
    }

    /// docs/simulator.md's table of scene fields says what `field` says: every default, every
    /// range, every choice; the writer options' defaults are the format's.
    #[test]
    fn docs_table_matches_the_fields() {
        let docs = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../docs/simulator.md"
        ))
        .unwrap();
        let number = |key: &str, cell: &str, want: f64| {
            let got: f64 = cell
                .parse()
                .unwrap_or_else(|_| panic!("`{key}`: default {cell:?} is not a number"));
            assert_eq!(got, want, "`{key}`: the docs say {got}, the code {want}");
        };
        for f in field::REALS {
            let [_, default, meaning] = docs_row(&docs, f.key);
            match f.default {
                Some(d) => number(f.key, default, d),
                None => assert!(
                    default.starts_with("required") || default.starts_with("the format's"),
                    "`{}`: default {default:?}",
                    f.key
                ),
            }
            // The packing fraction's upper end is the generator's limit, documented with it.
            if f.key != field::PACKING_FRACTION.key {
                assert!(
                    meaning.contains(&f.bounds.to_string()),
                    "`{}`: the docs do not give the range {}: {meaning:?}",
                    f.key,
                    f.bounds
                );
            }
        }
        for f in field::INTEGERS {
            let [_, default, meaning] = docs_row(&docs, f.key);
            match f.default {
                Some(d) => number(f.key, default, d as f64),
                None => assert!(
                    default.starts_with("required") || default.starts_with("the format's"),
                    "`{}`: default {default:?}",
                    f.key
                ),
            }
            assert!(
                meaning.contains(&f.range()),
                "`{}`: the docs do not give the range {}: {meaning:?}",
                f.key,
                f.range()
            );
        }
        for f in field::CHOICES {
            let [_, default, meaning] = docs_row(&docs, f.key);
            assert_eq!(default, format!("`\"{}\"`", f.default), "`{}`", f.key);
            for v in f.values {
                assert!(meaning.contains(&format!("\"{v}\"")), "`{}`: {v}", f.key);
            }
        }
        let w = grainflow_format::WriterOptions::default();
        let fmt_default = |f: &str| docs_row(&docs, f)[1].to_owned();
        assert_eq!(
            fmt_default(field::CHUNK_SIZE.key),
            format!(
                "the format's ({} MiB compact, {} MiB full)",
                grainflow_format::writer::default_chunk_size(grainflow_format::Encoding::Compact)
                    >> 20,
                grainflow_format::writer::default_chunk_size(grainflow_format::Encoding::Full)
                    >> 20
            )
        );
        assert_eq!(
            fmt_default(field::COMPRESSION_LEVEL.key),
            format!("the format's ({})", w.compression_level)
        );
        assert_eq!(
            fmt_default(field::FLUSH_EVERY_STEPS.key),
            format!("the format's ({})", w.flush_every_steps)
        );
        assert_eq!(
            fmt_default(field::KEY_FRAME_INTERVAL.key),
            format!("the format's ({})", w.key_frame_interval)
        );
        assert!(w.flush_interval.is_none());
        assert_eq!(
            fmt_default(field::FLUSH_INTERVAL_SECONDS.key),
            "the format's (off)"
        );
    }

    /// A default changed in the field table is what a scene without the key resolves to.
    #[test]
    fn an_unset_field_resolves_to_its_table_default() {
        let s = Scene::from_toml(&base()).unwrap().resolve().unwrap();
        assert_eq!(s.seed, field::SEED.default.unwrap());
        assert_eq!(s.shear_rate, field::SHEAR_RATE.default.unwrap());
        assert_eq!(s.dt, field::DT.default.unwrap());
        assert_eq!(s.solver.tolerance, field::TOLERANCE.default.unwrap());
        assert_eq!(
            u64::from(s.solver.max_sweeps),
            field::MAX_SWEEPS.default.unwrap()
        );
        assert_eq!(s.solver.relaxation, field::RELAXATION.default.unwrap());
        assert_eq!(s.areal_density, field::AREAL_DENSITY.default.unwrap());
        assert_eq!(
            s.distribution,
            SizeDistribution::Bidisperse {
                ratio: field::DIAMETER_RATIO.default.unwrap(),
                large_fraction: field::LARGE_FRACTION.default.unwrap(),
            }
        );
    }

    /// Overrides set values in existing and new tables, parse TOML values (a bare word is a
    /// string), and bad ones are named; an unknown key is rejected when the scene is parsed.
    #[test]
    fn overrides_set_fields_of_a_template() {
        let text = with_overrides(
            &base(),
            &[
                "flow.restitution=0.92".into(),
                "grains.count = 200".into(),
                "time.stepping=adaptive".into(),
                "solver.tolerance=1e-6".into(),
                "seed=7".into(),
            ],
        )
        .unwrap();
        let s = Scene::from_toml(&text).unwrap().resolve().unwrap();
        assert_eq!(s.restitution, 0.92);
        assert_eq!(s.grain_count(), 200);
        assert!(matches!(s.stepping, Stepping::Adaptive { .. }));
        assert_eq!(s.solver.tolerance, 1e-6);
        assert_eq!(s.seed, 7);
        for (set, needle) in [
            ("flow.restitution", "KEY=VALUE"),
            ("flow..restitution=1", "dotted key"),
            ("flow.restitution.x=1", "flow.restitution is a value"),
        ] {
            let e = with_overrides(&base(), &[set.into()])
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle) && e.contains(set), "{set}: {e}");
        }
        let text = with_overrides(&base(), &["flow.restitutio=0.5".into()]).unwrap();
        let e = Scene::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("restitutio"), "{e}");
        assert_eq!(with_overrides(&base(), &[]).unwrap(), base());
    }

    #[test]
    fn unsheared_scene_uses_time() {
        let text = "[grains]\ncount = 100\ndistribution = \"monodisperse\"\n[flow]\npacking_fraction = 0.3\nrestitution = 1.0\nshear_rate = 0.0\ninitial_temperature = 1.0\n[time]\ndt = 2e-3\nduration = 1.0\n";
        let s = Scene::from_toml(text).unwrap().resolve().unwrap();
        assert_eq!(s.total_steps, 500);
        assert!(err_of(&text.replace("duration", "strain")).contains("time.strain"));
    }
}
