//! The extension point: an [`Observable`] turns batches of steps into per-step time series,
//! and optionally into tables and scalars at the end; a [`Derived`] quantity is a formula
//! over the steady-state means. Both are registered in [`crate::registry`], the one place to
//! touch when adding one (see `docs/analysis.md`, "Adding an observable").

use polars::prelude::DataFrame;

use crate::error::Result;
use crate::frames::Batch;
use crate::options::RunContext;

/// A per-step time series produced by an observable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeriesSpec {
    /// Column name (snake_case), also the summary column of its steady-state mean.
    pub name: &'static str,
    /// Unit, in the units of `docs/units.md`.
    pub unit: &'static str,
    /// One line: what it is and the paper's equation.
    pub description: &'static str,
    /// Whether its steady-state mean and error go into the summary table.
    pub summary: bool,
}

impl SeriesSpec {
    /// A series whose mean goes into the summary.
    pub const fn new(name: &'static str, unit: &'static str, description: &'static str) -> Self {
        Self {
            name,
            unit,
            description,
            summary: true,
        }
    }

    /// A series kept only in the time-series table.
    pub const fn series_only(self) -> Self {
        Self {
            summary: false,
            ..self
        }
    }
}

/// A handle to one series of an observable: its spec and its column in [`BatchValues`].
/// Declared with [`declare_series!`], which numbers the handles in declaration order, so that a
/// value is written to a series by name and the order of a list cannot drift from the specs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Series {
    /// Column of the series in its observable's [`BatchValues`].
    pub index: usize,
    /// Name, unit and description.
    pub spec: SeriesSpec,
}

/// Declares the series of an observable once: one handle constant per series
/// ([`Series`], numbered in order) and `SERIES`, the list its `series()` returns.
///
/// ```ignore
/// declare_series! {
///     P_S = SeriesSpec::new("p_s", "m/t²", "static pressure (Eq. 3)");
///     S_S = SeriesSpec::new("s_s", "m/t²", "static shear stress (Eq. 3)");
/// }
/// ```
#[macro_export]
macro_rules! declare_series {
    ($($(#[$m:meta])* $handle:ident = $spec:expr;)+) => {
        $crate::declare_series!(@at 0usize; $($(#[$m])* $handle = $spec;)+);
        /// Every series of this observable, in column order.
        pub const SERIES: &[$crate::observable::Series] = &[$($handle),+];
    };
    (@at $k:expr; $(#[$m:meta])* $handle:ident = $spec:expr; $($rest:tt)*) => {
        $(#[$m])*
        #[doc = concat!("Series handle: `", stringify!($spec), "`.")]
        pub const $handle: $crate::observable::Series =
            $crate::observable::Series { index: $k, spec: $spec };
        $crate::declare_series!(@at $k + 1usize; $($rest)*);
    };
    (@at $k:expr;) => {};
}

/// Values of every series of an observable over one batch, written through its [`Series`]
/// handles; `None` where a value is undefined (not sampled, no previous step, not finite).
#[derive(Debug, Clone, PartialEq)]
pub struct BatchValues {
    columns: Vec<Vec<Option<f64>>>,
}

impl BatchValues {
    /// Empty columns for `series` with room for `steps` values each.
    pub fn new(series: &[Series], steps: usize) -> Self {
        Self {
            columns: (0..series.len())
                .map(|_| Vec::with_capacity(steps))
                .collect(),
        }
    }

    /// Columns for `series` holding `steps` undefined values, to be filled by [`set`](Self::set).
    pub fn undefined(series: &[Series], steps: usize) -> Self {
        Self {
            columns: vec![vec![None; steps]; series.len()],
        }
    }

    /// Appends `v` to series `s` (`None` if it is not finite).
    pub fn push(&mut self, s: Series, v: f64) {
        self.columns[s.index].push(v.is_finite().then_some(v));
    }

    /// Appends `v` to series `s` (`None` stays undefined, as does a value that is not finite).
    pub fn push_opt(&mut self, s: Series, v: Option<f64>) {
        self.columns[s.index].push(v.filter(|x| x.is_finite()));
    }

    /// Appends an undefined value to each of `series`.
    pub fn push_undefined(&mut self, series: &[Series]) {
        for s in series {
            self.columns[s.index].push(None);
        }
    }

    /// Sets step `k` of series `s`.
    pub fn set(&mut self, s: Series, k: usize, v: Option<f64>) {
        self.columns[s.index][k] = v.filter(|x| x.is_finite());
    }

    /// The value of series `s` at step `k` of the batch.
    pub fn get(&self, s: Series, k: usize) -> Option<f64> {
        self.columns.get(s.index)?.get(k).copied().flatten()
    }

    /// The columns, in series order.
    pub fn into_columns(self) -> Vec<Vec<Option<f64>>> {
        self.columns
    }
}

/// A scalar an observable computes at the end (e.g. ⟨ℓ⟩ from the accumulated C(ℓ)), with its
/// leave-one-block-out values for the jackknife error.
#[derive(Debug, Clone, PartialEq)]
pub struct Scalar {
    /// Summary column name.
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// One line description.
    pub description: &'static str,
    /// Value on all steps.
    pub value: Option<f64>,
    /// Value leaving out each jackknife block in turn.
    pub leave_one_out: Vec<Option<f64>>,
}

/// What an observable hands over after the last batch.
#[derive(Default)]
pub struct Finished {
    /// Scalars for the summary.
    pub scalars: Vec<Scalar>,
    /// Named tables, written as `<run>/<name>.parquet` (e.g. `force_corr`, `clusters`).
    pub tables: Vec<(String, DataFrame)>,
    /// Warnings for the report.
    pub warnings: Vec<String>,
}

/// What an observable reads of a [`Batch`] beyond the per-step fields and the grains: the
/// recorded contacts, and the per-contact histories the frame builder computes from the
/// previous steps. The reader decodes and the builder computes only what the selected
/// observables declare (`analyze --observables`), so a pass that needs no collision episodes
/// does not pay for tracking them, and one that reads no contact does not decode them; what is
/// not decoded or computed is an empty slice in [`crate::frames::StepData`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Inputs {
    /// The recorded per-contact columns (pairs, normals, gaps, impulses, u⁻, images); implied
    /// by each of the histories below, which are built from them.
    pub contacts: bool,
    /// `was_active_prev` and `has_prev`.
    pub previous_contacts: bool,
    /// Collision episodes at the chosen threshold ε: `episode_start`, `episode_known`,
    /// `engaged`.
    pub episodes: bool,
    /// Episodes also at [`crate::episodes::SENSITIVITY_THRESHOLDS`]
    /// ([`Batch::sensitivity_starts`]); implies `episodes`.
    pub sensitivity_episodes: bool,
}

impl Inputs {
    /// The per-step fields and the grains only.
    pub const NONE: Self = Self {
        contacts: false,
        previous_contacts: false,
        episodes: false,
        sensitivity_episodes: false,
    };
    /// Everything the builder can compute (exports, replay, and the default of
    /// [`Observable::inputs`]).
    pub const ALL: Self = Self {
        contacts: true,
        previous_contacts: true,
        episodes: true,
        sensitivity_episodes: true,
    };

    /// Whether the recorded contacts must be decoded: asked for, or read by a history.
    pub fn reads_contacts(self) -> bool {
        let Self {
            contacts,
            previous_contacts,
            episodes,
            sensitivity_episodes,
        } = self;
        contacts || previous_contacts || episodes || sensitivity_episodes
    }

    /// What either needs.
    pub fn union(self, other: Self) -> Self {
        let Self {
            contacts,
            previous_contacts,
            episodes,
            sensitivity_episodes,
        } = other;
        Self {
            contacts: self.contacts || contacts,
            previous_contacts: self.previous_contacts || previous_contacts,
            episodes: self.episodes || episodes,
            sensitivity_episodes: self.sensitivity_episodes || sensitivity_episodes,
        }
    }
}

/// A compute style: consumes the steps of a run batch by batch, in step order.
pub trait Observable: Send {
    /// Short name used in messages.
    fn name(&self) -> &'static str;
    /// What it reads beyond the recorded columns (default: everything, which is always
    /// correct; an observable that declares less is faster when run alone).
    fn inputs(&self) -> Inputs {
        Inputs::ALL
    }
    /// The per-step series it produces (its `SERIES` from [`declare_series!`]).
    fn series(&self) -> &'static [Series];
    /// Processes one batch (the steps of one MCAP chunk, in order).
    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues>;
    /// Called after the last batch.
    fn finish(&mut self, _ctx: &RunContext) -> Result<Finished> {
        Ok(Finished::default())
    }
}

/// Looks up the steady-state value of a series mean or scalar by name.
pub type Lookup<'a> = &'a dyn Fn(&str) -> Option<f64>;

/// A derived quantity: a formula over steady-state means (and scalars); its error is the
/// jackknife over blocks, evaluating the same formula on leave-one-block-out means.
#[derive(Debug, Clone, Copy)]
pub struct Derived {
    /// Summary column name.
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// One line description with the formula.
    pub description: &'static str,
    /// The formula; `None` when undefined (e.g. a zero denominator).
    pub eval: fn(Lookup<'_>, &RunContext) -> Option<f64>,
}

/// `a / b` when both exist and b ≠ 0 and the result is finite.
pub fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    let (a, b) = (a?, b?);
    let r = a / b;
    (b != 0.0 && r.is_finite()).then_some(r)
}
