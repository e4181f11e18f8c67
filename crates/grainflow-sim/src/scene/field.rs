//! Every field of a scene file, written once: its TOML key, its default and what it allows.
//! [`super::Scene::resolve`] validates and fills in defaults through these constants only, and
//! a test checks the table of `docs/simulator.md` against them, so a default or a range cannot
//! drift between the code and the docs.

use std::fmt;

use super::SceneError;

/// One end of an allowed range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum End {
    /// The value itself is allowed.
    Closed(f64),
    /// Values up to, not including, this one.
    Open(f64),
    /// No bound on this side.
    Unbounded,
}

/// The allowed range of a real field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Lower end.
    pub lo: End,
    /// Upper end.
    pub hi: End,
}

impl Bounds {
    /// Whether `v` (finite) lies in the range.
    pub fn contains(&self, v: f64) -> bool {
        let lo = match self.lo {
            End::Closed(l) => v >= l,
            End::Open(l) => v > l,
            End::Unbounded => true,
        };
        let hi = match self.hi {
            End::Closed(h) => v <= h,
            End::Open(h) => v < h,
            End::Unbounded => true,
        };
        lo && hi
    }
}

/// A number as the docs and the errors write it: plain, or `1e12` for large magnitudes.
fn number(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e5).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl fmt::Display for Bounds {
    /// Interval notation: `[1, 10]`, `(0, 0.5]`, `[0, ∞)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let lo = match self.lo {
            End::Closed(l) => format!("[{}", number(l)),
            End::Open(l) => format!("({}", number(l)),
            End::Unbounded => "(−∞".to_owned(),
        };
        let hi = match self.hi {
            End::Closed(h) => format!("{}]", number(h)),
            End::Open(h) => format!("{})", number(h)),
            End::Unbounded => "∞)".to_owned(),
        };
        write!(f, "{lo}, {hi}")
    }
}

/// A real-valued field.
#[derive(Clone, Copy, Debug)]
pub struct Real {
    /// Dotted TOML key, e.g. `flow.restitution`.
    pub key: &'static str,
    /// Value when the scene does not give one (`None`: required, or no default of its own).
    pub default: Option<f64>,
    /// Allowed values.
    pub bounds: Bounds,
}

impl Real {
    /// `v` if it is finite and inside the bounds, else an error naming the key and the range.
    pub fn check(&self, v: f64) -> Result<f64, SceneError> {
        if !v.is_finite() {
            return Err(super::invalid(self.key, v, "must be a finite number"));
        }
        if self.bounds.contains(v) {
            Ok(v)
        } else {
            Err(super::invalid(
                self.key,
                v,
                format!("allowed range {}", self.bounds),
            ))
        }
    }

    /// The value given, or the default, checked; a missing required value is an error.
    pub fn resolve(&self, given: Option<f64>) -> Result<f64, SceneError> {
        let v = given
            .or(self.default)
            .ok_or(SceneError::Missing(self.key))?;
        self.check(v)
    }

    /// The value given, checked (`None` if not given: someone else's default applies).
    pub fn optional(&self, given: Option<f64>) -> Result<Option<f64>, SceneError> {
        given.map(|v| self.check(v)).transpose()
    }
}

/// An integer field, allowed in `[lo, hi]`.
#[derive(Clone, Copy, Debug)]
pub struct Integer {
    /// Dotted TOML key.
    pub key: &'static str,
    /// Value when the scene does not give one (`None`: required, or no default of its own).
    pub default: Option<u64>,
    /// Smallest allowed value.
    pub lo: u64,
    /// Largest allowed value.
    pub hi: u64,
}

impl Integer {
    /// The allowed range in interval notation.
    pub fn range(&self) -> String {
        let n = |v: u64| {
            if v >= 100_000 && v.is_multiple_of(10u64.pow(v.ilog10())) {
                format!("1e{}", v.ilog10())
            } else if v == u64::MAX {
                "2⁶⁴ − 1".to_owned()
            } else {
                v.to_string()
            }
        };
        format!("[{}, {}]", n(self.lo), n(self.hi))
    }

    /// `v` if it lies in `[lo, hi]`, else an error naming the key and the range; takes any
    /// integer type so that a negative value is reported, not wrapped.
    pub fn check(&self, v: impl Into<i128> + Copy + fmt::Display) -> Result<u64, SceneError> {
        match u64::try_from(v.into()) {
            Ok(u) if (self.lo..=self.hi).contains(&u) => Ok(u),
            _ => Err(super::invalid(
                self.key,
                v,
                format!("allowed range {}", self.range()),
            )),
        }
    }

    /// The value given, or the default, checked; a missing required value is an error.
    pub fn resolve(&self, given: Option<u64>) -> Result<u64, SceneError> {
        let v = given
            .or(self.default)
            .ok_or(SceneError::Missing(self.key))?;
        self.check(v)
    }
}

/// A text field with a fixed set of values.
#[derive(Clone, Copy, Debug)]
pub struct Choice {
    /// Dotted TOML key.
    pub key: &'static str,
    /// Value when the scene does not give one.
    pub default: &'static str,
    /// The values allowed.
    pub values: &'static [&'static str],
}

impl Choice {
    /// The value given, or the default, if it is one of `values`; else an error listing them.
    pub fn resolve(&self, given: Option<&str>) -> Result<&'static str, SceneError> {
        let v = given.unwrap_or(self.default);
        self.values
            .iter()
            .copied()
            .find(|&c| c == v)
            .ok_or_else(|| {
                let list: Vec<String> = self.values.iter().map(|c| format!("\"{c}\"")).collect();
                super::invalid(
                    self.key,
                    format!("\"{v}\""),
                    format!("one of {}", list.join(", ")),
                )
            })
    }
}

const fn closed(lo: f64, hi: f64) -> Bounds {
    Bounds {
        lo: End::Closed(lo),
        hi: End::Closed(hi),
    }
}

const fn open_closed(lo: f64, hi: f64) -> Bounds {
    Bounds {
        lo: End::Open(lo),
        hi: End::Closed(hi),
    }
}

const fn open(lo: f64, hi: f64) -> Bounds {
    Bounds {
        lo: End::Open(lo),
        hi: End::Open(hi),
    }
}

const POSITIVE: Bounds = Bounds {
    lo: End::Open(0.0),
    hi: End::Unbounded,
};

const NON_NEGATIVE: Bounds = Bounds {
    lo: End::Closed(0.0),
    hi: End::Unbounded,
};

/// `seed`.
pub const SEED: Integer = Integer {
    key: "seed",
    default: Some(1),
    lo: 0,
    hi: u64::MAX,
};
/// `grains.count`: N.
pub const COUNT: Integer = Integer {
    key: "grains.count",
    default: None,
    lo: 1,
    hi: 10_000_000,
};
/// `grains.distribution`.
pub const DISTRIBUTION: Choice = Choice {
    key: "grains.distribution",
    default: "bidisperse",
    values: &["monodisperse", "bidisperse", "polydisperse"],
};
/// `grains.placement`: how the initial positions are placed before their overlaps are removed
/// (`packing::Placement`).
pub const PLACEMENT: Choice = Choice {
    key: "grains.placement",
    default: "stratified",
    values: &["stratified", "uniform"],
};
/// `grains.diameter_ratio` (bidisperse).
pub const DIAMETER_RATIO: Real = Real {
    key: "grains.diameter_ratio",
    default: Some(1.4),
    bounds: closed(1.0, 10.0),
};
/// `grains.large_fraction` (bidisperse).
pub const LARGE_FRACTION: Real = Real {
    key: "grains.large_fraction",
    default: Some(0.5),
    bounds: closed(0.0, 1.0),
};
/// `grains.polydispersity` (polydisperse).
pub const POLYDISPERSITY: Real = Real {
    key: "grains.polydispersity",
    default: Some(0.2),
    bounds: closed(0.0, 0.9),
};
/// `grains.areal_density`: ρ.
pub const AREAL_DENSITY: Real = Real {
    key: "grains.areal_density",
    default: Some(1.0),
    bounds: POSITIVE,
};
/// `flow.packing_fraction`: ν (its upper end is the generator's limit for the distribution,
/// [`super::SizeDistribution::generator_limit`], checked by `resolve`).
pub const PACKING_FRACTION: Real = Real {
    key: "flow.packing_fraction",
    default: None,
    bounds: open_closed(0.0, 1.0),
};
/// `flow.restitution`: e.
pub const RESTITUTION: Real = Real {
    key: "flow.restitution",
    default: None,
    bounds: closed(0.0, 1.0),
};
/// `flow.shear_rate`: γ̇ (0: no Lees–Edwards).
pub const SHEAR_RATE: Real = Real {
    key: "flow.shear_rate",
    default: Some(1.0),
    bounds: closed(0.0, 1e12),
};
/// `flow.initial_temperature`: T₀.
pub const INITIAL_TEMPERATURE: Real = Real {
    key: "flow.initial_temperature",
    default: Some(0.0),
    bounds: NON_NEGATIVE,
};
/// `flow.aspect_ratio`: L_x/L_y.
pub const ASPECT_RATIO: Real = Real {
    key: "flow.aspect_ratio",
    default: Some(1.0),
    bounds: closed(0.01, 100.0),
};
/// `time.dt`: Δt·γ̇ (sheared) or Δt. The default is within 2 % of the Δt → 0 limit in loose flow
/// (ν ≤ 0.7); dense flow needs 10⁻⁴ … 3·10⁻⁵ (docs/bench/accuracy.md).
pub const DT: Real = Real {
    key: "time.dt",
    default: Some(1e-3),
    bounds: open_closed(0.0, 1.0),
};
/// `time.strain`: run length γ̇ t (sheared scenes).
pub const STRAIN: Real = Real {
    key: "time.strain",
    default: None,
    bounds: NON_NEGATIVE,
};
/// `time.duration`: run length t.
pub const DURATION: Real = Real {
    key: "time.duration",
    default: None,
    bounds: NON_NEGATIVE,
};
/// `time.warmup_strain` (sheared scenes).
pub const WARMUP_STRAIN: Real = Real {
    key: "time.warmup_strain",
    default: Some(0.0),
    bounds: NON_NEGATIVE,
};
/// `time.warmup_time`.
pub const WARMUP_TIME: Real = Real {
    key: "time.warmup_time",
    default: Some(0.0),
    bounds: NON_NEGATIVE,
};
/// `time.stepping`.
pub const STEPPING: Choice = Choice {
    key: "time.stepping",
    default: "fixed",
    values: &["fixed", "adaptive"],
};
/// `time.max_approach` (adaptive stepping), in σ.
pub const MAX_APPROACH: Real = Real {
    key: "time.max_approach",
    default: Some(0.005),
    bounds: open_closed(0.0, 0.5),
};
/// `solver.tolerance` (chosen from the speed–error study, docs/performance.md).
pub const TOLERANCE: Real = Real {
    key: "solver.tolerance",
    default: Some(1e-4),
    bounds: open(0.0, 1.0),
};
/// `solver.max_sweeps`.
pub const MAX_SWEEPS: Integer = Integer {
    key: "solver.max_sweeps",
    default: Some(5000),
    lo: 1,
    hi: 10_000_000,
};
/// `solver.relaxation`: ω.
pub const RELAXATION: Real = Real {
    key: "solver.relaxation",
    default: Some(1.0),
    bounds: open(0.0, 2.0),
};
/// `solver.relaxation_rule`: "fixed" (ω = `solver.relaxation`) or "adaptive" (Hageman and
/// Young's adaptive SOR, [`crate::solver::RelaxationRule::Adaptive`]). The default is
/// adaptive unless the scene gives ω ([`crate::scene::default_relaxation_rule`]).
pub const RELAXATION_RULE: Choice = Choice {
    key: "solver.relaxation_rule",
    default: "adaptive",
    values: &["fixed", "adaptive"],
};
/// `solver.activation`.
pub const ACTIVATION: Choice = Choice {
    key: "solver.activation",
    default: "overlap",
    values: &["overlap", "predictive"],
};
/// `record.encoding`: "compact" (schema 2, derived columns left out) or "full" (schema 1).
pub const ENCODING: Choice = Choice {
    key: "record.encoding",
    default: grainflow_format::Encoding::DEFAULT.name(),
    values: &[
        grainflow_format::Encoding::ALL[0].name(),
        grainflow_format::Encoding::ALL[1].name(),
    ],
};
/// `record.chunk_size` in bytes (default: the format's).
pub const CHUNK_SIZE: Integer = Integer {
    key: "record.chunk_size",
    default: None,
    lo: 1,
    hi: u64::MAX,
};
/// `record.compression_level`: 0 stores chunks uncompressed, 1 (fastest) to 22 (smallest) zstd;
/// zstd's negative "fast" levels are not available through MCAP (default: the format's).
pub const COMPRESSION_LEVEL: Integer = Integer {
    key: "record.compression_level",
    default: None,
    lo: 0,
    hi: 22,
};
/// `record.flush_every_steps` (default: the format's).
pub const FLUSH_EVERY_STEPS: Integer = Integer {
    key: "record.flush_every_steps",
    default: None,
    lo: 1,
    hi: u64::MAX,
};
/// `record.key_frame_interval` (compact recordings; default: the format's).
pub const KEY_FRAME_INTERVAL: Integer = Integer {
    key: "record.key_frame_interval",
    default: None,
    lo: 1,
    hi: u64::MAX,
};
/// `record.flush_interval_seconds` (default: off).
pub const FLUSH_INTERVAL_SECONDS: Real = Real {
    key: "record.flush_interval_seconds",
    default: None,
    bounds: POSITIVE,
};

/// Every real field, for the docs check.
pub const REALS: &[Real] = &[
    DIAMETER_RATIO,
    LARGE_FRACTION,
    POLYDISPERSITY,
    AREAL_DENSITY,
    PACKING_FRACTION,
    RESTITUTION,
    SHEAR_RATE,
    INITIAL_TEMPERATURE,
    ASPECT_RATIO,
    DT,
    STRAIN,
    DURATION,
    WARMUP_STRAIN,
    WARMUP_TIME,
    MAX_APPROACH,
    TOLERANCE,
    RELAXATION,
    FLUSH_INTERVAL_SECONDS,
];
/// Every integer field, for the docs check.
pub const INTEGERS: &[Integer] = &[
    SEED,
    COUNT,
    MAX_SWEEPS,
    CHUNK_SIZE,
    COMPRESSION_LEVEL,
    FLUSH_EVERY_STEPS,
    KEY_FRAME_INTERVAL,
];
/// Every choice field, for the docs check.
pub const CHOICES: &[Choice] = &[
    DISTRIBUTION,
    PLACEMENT,
    STEPPING,
    RELAXATION_RULE,
    ACTIVATION,
    ENCODING,
];
