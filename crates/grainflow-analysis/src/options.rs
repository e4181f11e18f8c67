//! What to analyse and how: [`AnalysisOptions`] (user choices) and [`RunContext`] (the
//! constants of one recording, resolved from its header and the options).

use std::path::{Path, PathBuf};

use grainflow_format::{Recording, StepRange};

use crate::error::{AnalysisError, Result};
use crate::geometry::LeesEdwardsBox;
use crate::observables::forces::ForceOptions;
use crate::observables::networks::NetworkOptions;
use crate::observables::vcorr::VcorrOptions;

/// Which steps of a recording to analyse. Ranges are half-open, `[from, to)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Selection {
    /// Every step (subject to the warm-up cut).
    #[default]
    All,
    /// Steps with index in `[from, to)`.
    Steps(u64, u64),
    /// Steps whose time n Δt lies in `[t0, t1)`.
    Time(f64, f64),
    /// Steps whose strain γ̇ n Δt lies in `[g0, g1)` (sheared runs only).
    Strain(f64, f64),
}

impl Selection {
    /// Parses `A..B` (either side may be empty) for the given kind: `steps`, `time` or
    /// `strain`.
    pub fn parse(kind: &str, text: &str) -> Result<Self> {
        let (a, b) = text.split_once("..").ok_or_else(|| {
            AnalysisError::Option(format!(
                "--{kind} expects A..B (either side may be empty), got {text:?}"
            ))
        })?;
        let num = |s: &str, default: f64| -> Result<f64> {
            if s.trim().is_empty() {
                Ok(default)
            } else {
                s.trim()
                    .parse::<f64>()
                    .map_err(|_| AnalysisError::Option(format!("--{kind}: {s:?} is not a number")))
            }
        };
        let (lo, hi) = (num(a, 0.0)?, num(b, f64::INFINITY)?);
        if lo.is_nan() || hi.is_nan() || hi < lo || lo < 0.0 {
            return Err(AnalysisError::Option(format!(
                "--{kind} {text}: expected 0 ≤ A ≤ B"
            )));
        }
        Ok(match kind {
            "steps" => Self::Steps(lo as u64, if hi.is_finite() { hi as u64 } else { u64::MAX }),
            "time" => Self::Time(lo, hi),
            "strain" => Self::Strain(lo, hi),
            other => return Err(AnalysisError::Option(format!("unknown selection {other}"))),
        })
    }
}

/// How the N_c normalisation N_c = 2 (⟨ℓ⟩ / ⟨ℓ⟩_ref)² gets its reference.
#[derive(Debug, Clone, PartialEq)]
pub enum NcReference {
    /// A recording (analysed with the same options if it is not among the inputs), e.g. the
    /// e = 0.92, lowest-density run.
    Recording(PathBuf),
    /// A reference length ⟨ℓ⟩_ref in σ, e.g. from an earlier analysis.
    Length(f64),
}

/// Strain per unit time of the windows that options give "in strain (time units without
/// shear)" (`network_window`, `force_window`): |γ̇|, or 1 in a run without shear.
pub fn window_rate(shear_rate: f64) -> f64 {
    if shear_rate == 0.0 {
        1.0
    } else {
        shear_rate.abs()
    }
}

/// Relative slack of a window's end, for the rounding of summed time steps: a window of 10 Δt
/// is 10 steps, not 11.
pub const WINDOW_SLACK: f64 = 1e-9;

/// Consecutive windows of one duration over the analysed steps: a window closes at the first
/// step at which its steps, each standing for its Δt_n, span at least the duration (0: every
/// step is a window), and the next one starts with the following step.
#[derive(Debug, Clone, Copy, Default)]
pub struct WindowClock {
    /// The duration in strain (time without shear), less the slack.
    target: f64,
    /// [`window_rate`] of the run.
    rate: f64,
    /// Strain and time the current window spans so far.
    span: f64,
    time: f64,
}

impl WindowClock {
    /// Windows of `window` strain (time units without shear) in a run sheared at `shear_rate`.
    pub fn new(window: f64, shear_rate: f64) -> Self {
        Self {
            target: window * (1.0 - WINDOW_SLACK),
            rate: window_rate(shear_rate),
            ..Self::default()
        }
    }

    /// Adds a step of time step `dt`; when it closes the window, returns the window's duration
    /// in time and starts the next one.
    pub fn tick(&mut self, dt: f64) -> Option<f64> {
        self.span += dt * self.rate;
        self.time += dt;
        if self.span < self.target {
            return None;
        }
        let time = self.time;
        self.span = 0.0;
        self.time = 0.0;
        Some(time)
    }
}

/// Default network window (strain), chosen in `docs/observables.md` ("Contact networks").
pub const NETWORK_WINDOW_DEFAULT: f64 = 0.0;
/// Default separation threshold ε (σ) of collision episodes, chosen in `docs/observables.md`
/// ("Collision episodes").
pub const EPISODE_THRESHOLD_DEFAULT: f64 = 1e-3;

/// User choices of an analysis. `Default` gives the paper's choices.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalysisOptions {
    /// Steps to analyse.
    pub selection: Selection,
    /// Also analyse the warm-up steps (index < `warmup_steps` of the header).
    pub include_warmup: bool,
    /// Skip chunks that cannot be read (`grainflow_format::Recording::skip_damaged`) instead
    /// of failing; every skipped chunk is named in a warning with the steps it held.
    pub skip_damaged: bool,
    /// Options of the velocity correlation (its own module defines, defaults and checks them).
    pub vcorr: VcorrOptions,
    /// Options of the force correlation C(ℓ), ⟨ℓ⟩ and N_c.
    pub forces: ForceOptions,
    /// Separation ε (σ) that ends a collision episode ([`crate::episodes`]): the events behind
    /// ω, χ, p^kt, Σ^bc, the velocity-correlation exclusion and the contact networks.
    pub episode_threshold: f64,
    /// Options of the contact networks.
    pub networks: NetworkOptions,
    /// Reference for N_c; `None` leaves `n_c` empty (null) with a warning.
    pub nc_reference: Option<NcReference>,
    /// Number of contiguous blocks for jackknife errors of derived quantities.
    pub jackknife_blocks: usize,
    /// Steps per bin of the binned time series (0 = automatic, about 200 bins).
    pub bin_steps: u64,
    /// Chunks decoded in parallel (0 = the number of rayon threads).
    pub window: usize,
    /// Draw PNG figures in [`crate::AnalysisReport::write`].
    pub figures: bool,
    /// The observables to run, by name ([`crate::registry::OBSERVABLE_NAMES`]); empty = all.
    /// Derived quantities whose inputs are not computed are null.
    pub observables: Vec<String>,
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        Self {
            selection: Selection::All,
            include_warmup: false,
            skip_damaged: false,
            vcorr: VcorrOptions::default(),
            forces: ForceOptions::default(),
            episode_threshold: EPISODE_THRESHOLD_DEFAULT,
            networks: NetworkOptions::default(),
            nc_reference: None,
            jackknife_blocks: 16,
            bin_steps: 0,
            window: 0,
            figures: true,
            observables: Vec::new(),
        }
    }
}

impl AnalysisOptions {
    /// Chunks decoded in parallel: `window`, or the rayon thread count when it is 0.
    pub fn decode_window(&self) -> usize {
        if self.window == 0 {
            rayon::current_num_threads()
        } else {
            self.window
        }
    }

    /// Checks the numeric options.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(AnalysisError::Option(m));
        if let Some(unknown) = self
            .observables
            .iter()
            .find(|o| !crate::registry::OBSERVABLE_NAMES.contains(&o.as_str()))
        {
            return bad(format!(
                "--observables: no observable named {unknown:?}; the observables are {}",
                crate::registry::OBSERVABLE_NAMES.join(", ")
            ));
        }
        self.vcorr.validate().or_else(bad)?;
        self.forces.validate().or_else(bad)?;
        self.networks.validate().or_else(bad)?;
        if !(self.episode_threshold.is_finite()
            && self.episode_threshold > 0.0
            && self.episode_threshold <= 0.5)
        {
            return bad(format!(
                "--episode-threshold must be in (0, 0.5] (σ), got {}",
                self.episode_threshold
            ));
        }
        if self.jackknife_blocks < 2 {
            return bad("at least 2 jackknife blocks are needed".into());
        }
        if let Some(NcReference::Length(l)) = self.nc_reference
            && !(l.is_finite() && l > 0.0)
        {
            return bad(format!("N_c reference length must be > 0, got {l}"));
        }
        Ok(())
    }
}

/// The constants of one recording, resolved from its header and the options.
#[derive(Debug, Clone)]
pub struct RunContext {
    /// The recording.
    pub path: PathBuf,
    /// Number of grains N.
    pub n: usize,
    /// Diameter of each grain (σ).
    pub diameter: Vec<f64>,
    /// Mass of each grain.
    pub mass: Vec<f64>,
    /// The box.
    pub bx: LeesEdwardsBox,
    /// Cell area A = L_x L_y.
    pub area: f64,
    /// Time step Δt.
    pub dt: f64,
    /// Restitution coefficient e.
    pub restitution: f64,
    /// Packing fraction ν (from the header).
    pub packing_fraction: f64,
    /// Mean diameter σ (1 by construction of the units).
    pub sigma: f64,
    /// Mean mass m̄.
    pub mean_mass: f64,
    /// Number density n = N / A.
    pub number_density: f64,
    /// Steps analysed: `[start, end)` with `end` the last readable step + 1.
    pub range: StepRange,
    /// Warm-up steps of the header.
    pub warmup_steps: u64,
    /// Number of jackknife blocks.
    pub jackknife_blocks: usize,
    /// The options.
    pub opts: AnalysisOptions,
}

impl RunContext {
    /// Resolves the context of an opened recording; errors on an unusable header or an empty
    /// selection.
    pub fn new(rec: &Recording, opts: &AnalysisOptions) -> Result<Self> {
        let path = rec.path().to_owned();
        let h = rec.header();
        let bad = |what: String| AnalysisError::BadHeader {
            path: path.clone(),
            what,
        };
        let s = h
            .scene
            .clone()
            .ok_or_else(|| bad("the header has no resolved scene".into()))?;
        let n = s.grain_count as usize;
        if n == 0 || s.diameter.len() != n || s.mass.len() != n {
            return Err(bad(format!(
                "grain_count {n} with {} diameters and {} masses",
                s.diameter.len(),
                s.mass.len()
            )));
        }
        if !(s.dt > 0.0 && s.box_x > 0.0 && s.box_y > 0.0) {
            return Err(bad(format!(
                "dt {} and box {} × {} must be positive",
                s.dt, s.box_x, s.box_y
            )));
        }
        if s.mass.iter().any(|m| !(m.is_finite() && *m > 0.0)) {
            return Err(bad("every grain mass must be finite and > 0".into()));
        }
        let adaptive = s.stepping.is_some();
        let range = resolve_range(
            rec,
            opts,
            &path,
            s.dt,
            s.shear_rate,
            s.warmup_steps,
            adaptive,
        )?;
        let area = s.box_x * s.box_y;
        let nf = n as f64;
        Ok(Self {
            path,
            n,
            sigma: s.diameter.iter().sum::<f64>() / nf,
            mean_mass: s.mass.iter().sum::<f64>() / nf,
            diameter: s.diameter,
            mass: s.mass,
            bx: LeesEdwardsBox {
                lx: s.box_x,
                ly: s.box_y,
                shear_rate: s.shear_rate,
            },
            area,
            dt: s.dt,
            restitution: s.restitution,
            packing_fraction: s.packing_fraction,
            number_density: nf / area,
            range,
            warmup_steps: s.warmup_steps,
            jackknife_blocks: opts.jackknife_blocks,
            opts: opts.clone(),
        })
    }

    /// Number of steps in the analysed range.
    pub fn step_count(&self) -> u64 {
        self.range.end - self.range.start
    }

    /// Jackknife block of a step of the range (contiguous blocks of equal length).
    pub fn block_of(&self, step: u64) -> usize {
        let len = self.step_count().max(1);
        let k = u128::from(step.saturating_sub(self.range.start)) * self.jackknife_blocks as u128
            / u128::from(len);
        (k as usize).min(self.jackknife_blocks - 1)
    }
}

/// The steps whose recorded time lies in `[t0, t1)`, for runs with adaptive time steps (where
/// t_n is not n Δt): one pass over the recording's steps.
fn steps_in_time(rec: &Recording, t0: f64, t1: f64) -> Result<StepRange> {
    let (mut start, mut end) = (None, None);
    for s in rec.steps(StepRange::all()) {
        let s = s?;
        if start.is_none() && s.time >= t0 {
            start = Some(s.step);
        }
        if s.time >= t1 {
            end = Some(s.step);
            break;
        }
    }
    Ok(match start {
        Some(a) => StepRange::new(a, end.unwrap_or(u64::MAX)),
        None => StepRange::new(u64::MAX, u64::MAX),
    })
}

fn resolve_range(
    rec: &Recording,
    opts: &AnalysisOptions,
    path: &Path,
    dt: f64,
    shear_rate: f64,
    warmup: u64,
    adaptive: bool,
) -> Result<StepRange> {
    let empty = |what: String| AnalysisError::EmptySelection {
        path: path.to_owned(),
        what,
    };
    let Some((first, last)) = rec.step_span() else {
        return Err(empty("the recording holds no complete step".into()));
    };
    let requested = match opts.selection {
        Selection::All => StepRange::all(),
        Selection::Steps(a, b) => StepRange::new(a, b),
        Selection::Time(t0, t1) if adaptive => steps_in_time(rec, t0, t1)?,
        Selection::Strain(g0, g1) if adaptive && shear_rate != 0.0 => {
            steps_in_time(rec, g0 / shear_rate, g1 / shear_rate)?
        }
        Selection::Time(t0, t1) => StepRange::from_time(t0, t1, dt),
        Selection::Strain(g0, g1) => {
            if shear_rate == 0.0 {
                return Err(AnalysisError::Option(format!(
                    "{}: --strain needs a sheared run (shear_rate is 0); use --time or --steps",
                    path.display()
                )));
            }
            StepRange::from_time(g0 / shear_rate, g1 / shear_rate, dt)
        }
    };
    let mut start = requested.start.max(first);
    if !opts.include_warmup {
        start = start.max(warmup);
    }
    let end = requested.end.min(last.saturating_add(1));
    if start >= end {
        // Say why in the user's terms: a range past the end needs other bounds, not the
        // warm-up; only a range that the warm-up cut emptied is helped by --include-warmup.
        let cut = if requested.start > last {
            ", which ends before the requested range starts".to_string()
        } else if !opts.include_warmup && warmup > 0 && requested.start < warmup {
            format!(", warm-up ends at step {warmup} (use --include-warmup to analyse it)")
        } else {
            String::new()
        };
        return Err(empty(format!(
            "no steps left to analyse: requested {requested}, the recording holds steps {first}..={last}{cut}"
        )));
    }
    Ok(StepRange::new(start, end))
}
