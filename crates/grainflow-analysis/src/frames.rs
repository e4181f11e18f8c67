//! The recording one MCAP chunk at a time: decoded columns for the observables, polars frames
//! on demand for exports.
//!
//! A [`Batch`] holds the decoded steps of one chunk. Observables read them through
//! [`Batch::step`], which borrows the decoded columns directly (no copy). The same data as
//! polars frames, built on demand ([`Batch::steps_frame`], [`Batch::grains_frame`],
//! [`Batch::contacts_frame`]; `grainflow export` writes them):
//!
//! | frame      | one row per      | columns |
//! |------------|------------------|---------|
//! | `steps`    | step             | step, time, strain, lees_edwards_offset, contacts, solver stats, the simulator's online diagnostics |
//! | `grains`   | grain and step   | step, time, strain, grain, diameter, mass, x, y, vx, vy |
//! | `contacts` | active contact   | step, i, j, nx, ny, gap, impulse, normal_velocity_pre, image_x, image_y, was_active_prev |
//!
//! `was_active_prev` is true when the pair (i, j) carried an impulse at the previous step; it is
//! null on the first step of a selection (no previous step read). `episode_start` is true when
//! the contact's impulse starts a collision episode ([`crate::episodes`], at the chosen
//! threshold ε), null where the history is unknown. The previous step's pairs and the open
//! episodes are carried across chunk boundaries by [`FrameBuilder`]. Units and signs:
//! `docs/units.md`.

use std::sync::Arc;

use grainflow_format::proto;
use polars::prelude::*;

use crate::episodes::{EpisodeTrackers, SENSITIVITY_THRESHOLDS, State, StepPairs};
use crate::error::{AnalysisError, Result};
use crate::observable::Inputs;
use crate::options::RunContext;

/// Unit and meaning of every column of the exported frames (units of `docs/units.md`: σ the mean
/// diameter, m the mass unit, t the time unit; the meanings are the schema's,
/// `schemas/grainflow/v1/step.proto`). One entry per name: a name means the same in every frame.
/// `grainflow export` writes them into each Parquet file's key–value metadata
/// (`grainflow.unit.NAME`, `grainflow.description.NAME`); docs/analysis.md tables them.
pub const COLUMN_DOCS: &[(&str, &str, &str)] = &[
    ("step", "1", "step index n (0 = the initial state)"),
    ("time", "t", "time t_n at the end of the step"),
    ("strain", "1", "strain γ̇ t_n"),
    (
        "lees_edwards_offset",
        "σ",
        "Lees–Edwards image offset δ(t_n) ∈ [0, box_x)",
    ),
    ("contacts", "1", "active contacts recorded at the step"),
    ("solver_sweeps", "1", "Gauss–Seidel sweeps performed"),
    ("solver_residual", "1", "final relative convergence norm"),
    (
        "solver_converged",
        "",
        "whether the norm fell below the tolerance within max_sweeps",
    ),
    (
        "solver_candidates",
        "1",
        "contacts in the solver's system, active or not",
    ),
    (
        "max_overlap",
        "σ",
        "largest overlap of active contacts at the end of the step",
    ),
    (
        "mean_overlap",
        "σ",
        "mean overlap of active contacts at the end of the step",
    ),
    (
        "online_static_xx",
        "m/t²",
        "simulator's static stress Σ^s_xx (Eq. 3), positive in compression",
    ),
    (
        "online_static_xy",
        "m/t²",
        "simulator's static stress Σ^s_xy (Eq. 3)",
    ),
    (
        "online_static_yy",
        "m/t²",
        "simulator's static stress Σ^s_yy (Eq. 3)",
    ),
    (
        "online_collisional_xx",
        "m/t²",
        "simulator's collisional stress Σ^bc_xx (Eq. 4)",
    ),
    (
        "online_collisional_xy",
        "m/t²",
        "simulator's collisional stress Σ^bc_xy (Eq. 4)",
    ),
    (
        "online_collisional_yy",
        "m/t²",
        "simulator's collisional stress Σ^bc_yy (Eq. 4)",
    ),
    (
        "online_kinetic_energy",
        "m σ²/t²",
        "fluctuating kinetic energy ½ Σ m |v − γ̇ (y − box_y/2) x̂|²",
    ),
    ("grain", "1", "grain index"),
    ("diameter", "σ", "grain diameter D"),
    ("mass", "m", "grain mass ρ π D²/4"),
    ("x", "σ", "position x, wrapped into [0, box_x)"),
    ("y", "σ", "position y, wrapped into [0, box_y)"),
    ("vx", "σ/t", "velocity x (laboratory frame)"),
    ("vy", "σ/t", "velocity y"),
    ("i", "1", "first grain of the contact (i < j)"),
    ("j", "1", "second grain of the contact"),
    ("nx", "1", "unit normal n̂ from i to j's image, x"),
    ("ny", "1", "unit normal n̂ from i to j's image, y"),
    (
        "gap",
        "σ",
        "surface gap at the mid-step configuration (negative = overlap)",
    ),
    (
        "impulse",
        "m σ/t",
        "normal impulse P ≥ 0 over the step; the force is P/Δt",
    ),
    (
        "normal_velocity_pre",
        "σ/t",
        "pre-collision normal relative velocity u⁻ (negative = approaching)",
    ),
    ("image_x", "1", "x image of j relative to i"),
    (
        "image_y",
        "1",
        "y image of j (±1 = across the sheared boundary)",
    ),
    (
        "was_active_prev",
        "",
        "the pair carried an impulse at the previous step (null on the first step read)",
    ),
    (
        "episode_start",
        "",
        "the impulse starts a collision episode (null where the history is unknown)",
    ),
];

/// The (unit, description) of a frame column, from [`COLUMN_DOCS`].
pub fn column_doc(name: &str) -> Option<(&'static str, &'static str)> {
    COLUMN_DOCS
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|&(_, u, d)| (u, d))
}

/// Columns of the `grains` frame.
pub const GRAIN_COLUMNS: &[&str] = &[
    "step", "time", "strain", "grain", "diameter", "mass", "x", "y", "vx", "vy",
];
/// Columns of the `contacts` frame.
pub const CONTACT_COLUMNS: &[&str] = &[
    "step",
    "i",
    "j",
    "nx",
    "ny",
    "gap",
    "impulse",
    "normal_velocity_pre",
    "image_x",
    "image_y",
    "was_active_prev",
    "episode_start",
];

/// The validated steps of one chunk, with `was_active_prev` and the collision episodes per
/// contact.
pub struct Batch {
    /// Decoded steps; `grains` and `contacts` are present and consistent with the header
    /// (checked by [`FrameBuilder::build`]).
    steps: Vec<proto::Step>,
    contact_off: Vec<usize>,
    was_prev: Vec<bool>,
    has_prev: Vec<bool>,
    /// Time step of each step.
    dt: Vec<f64>,
    /// Per episode tracker (0 = the chosen threshold, then [`SENSITIVITY_THRESHOLDS`]): per
    /// contact, whether its impulse starts an episode.
    starts: Vec<Vec<bool>>,
    /// Per step: whether the episode history was known (false on the first step).
    episode_known: Vec<bool>,
    /// Per step, the pairs engaged in a collision episode at the chosen threshold (impulse
    /// during the step, or episode still open at its end), sorted keys; `engaged_off[k]..
    /// engaged_off[k + 1]`.
    engaged: Vec<u64>,
    engaged_off: Vec<usize>,
    diameter: Arc<[f64]>,
    mass: Arc<[f64]>,
}

/// One step of a [`Batch`]: borrowed columns of the decoded step.
#[derive(Clone, Copy)]
pub struct StepData<'a> {
    /// Step index n.
    pub step: u64,
    /// Time n Δt.
    pub time: f64,
    /// Strain γ̇ t.
    pub strain: f64,
    /// Lees–Edwards offset δ of this step's positions.
    pub lees_edwards_offset: f64,
    /// The simulator's online observables for this step.
    pub diagnostics: proto::Diagnostics,
    /// Grain positions (wrapped) and laboratory velocities.
    pub x: &'a [f64],
    /// See `x`.
    pub y: &'a [f64],
    /// See `x`.
    pub vx: &'a [f64],
    /// See `x`.
    pub vy: &'a [f64],
    /// Contact pairs (i < j), in the solver's order.
    pub i: &'a [u32],
    /// See `i`.
    pub j: &'a [u32],
    /// Contact normals (i → j's image).
    pub nx: &'a [f64],
    /// See `nx`.
    pub ny: &'a [f64],
    /// Surface gaps at the mid-step configuration.
    pub gap: &'a [f64],
    /// Normal impulses P > 0.
    pub impulse: &'a [f64],
    /// Pre-collision normal relative velocities u⁻.
    pub normal_velocity_pre: &'a [f64],
    /// x image of j.
    pub image_x: &'a [i32],
    /// y image of j (across the sheared boundary).
    pub image_y: &'a [i32],
    /// Whether each contact's pair was active at the previous step (false if unknown; empty
    /// unless the builder was asked for [`Inputs::previous_contacts`]).
    pub was_active_prev: &'a [bool],
    /// Whether the previous step was read (so that `was_active_prev` is meaningful).
    pub has_prev: bool,
    /// Time step Δt_n that produced this step.
    pub dt: f64,
    /// Whether each contact's impulse starts a collision episode (chosen threshold ε; empty
    /// unless the builder was asked for [`Inputs::episodes`]).
    pub episode_start: &'a [bool],
    /// Whether the episode history of this step is known (false on the first analysed step:
    /// `episode_start` is then all false and means nothing; false when episodes are not
    /// computed).
    pub episode_known: bool,
    /// Pairs engaged in a collision episode at this step (impulse during it, or episode open
    /// at its end), as sorted [`crate::episodes::pair_key`]s (empty when episodes are not
    /// computed).
    pub engaged: &'a [u64],
}

const NO_GRAINS: &proto::Grains = &proto::Grains {
    x: Vec::new(),
    y: Vec::new(),
    vx: Vec::new(),
    vy: Vec::new(),
    derived_positions: None,
};
const NO_CONTACTS: &proto::Contacts = &proto::Contacts {
    i: Vec::new(),
    j: Vec::new(),
    nx: Vec::new(),
    ny: Vec::new(),
    gap: Vec::new(),
    impulse: Vec::new(),
    normal_velocity_pre: Vec::new(),
    image_x: Vec::new(),
    image_y: Vec::new(),
    derived_geometry: false,
};

fn col<T>(name: &str, v: Vec<T::Native>) -> Column
where
    T: PolarsNumericType,
    ChunkedArray<T>: IntoSeries,
{
    ChunkedArray::<T>::from_vec(name.into(), v)
        .into_series()
        .into_column()
}

impl Batch {
    /// Number of steps.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether the batch holds no step.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// Step indices of the batch, in order.
    pub fn step_indices(&self) -> impl Iterator<Item = u64> + '_ {
        self.steps.iter().map(|s| s.step)
    }

    /// Total number of contacts over the batch's steps.
    pub fn contact_rows(&self) -> usize {
        self.contact_off.last().copied().unwrap_or(0)
    }

    /// The k-th step of the batch. The recorded message is destructured field by field, so a
    /// field added to `grainflow.v1.Step` does not compile here until it is passed on or named
    /// as left out.
    pub fn step(&self, k: usize) -> StepData<'_> {
        let proto::Step {
            step,
            time,
            strain,
            lees_edwards_offset,
            grains,
            contacts,
            // Solver statistics are read through the steps frame, not by observables.
            solver: _,
            diagnostics,
            // Δt_n with the header's dt filled in for fixed-step runs: `self.dt`.
            dt: _,
        } = &self.steps[k];
        let proto::Grains {
            x,
            y,
            vx,
            vy,
            // The reader restores compact steps: never set here.
            derived_positions: _,
        } = grains.as_ref().unwrap_or(NO_GRAINS);
        let proto::Contacts {
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
            derived_geometry: _,
        } = contacts.as_ref().unwrap_or(NO_CONTACTS);
        let (c0, c1) = (self.contact_off[k], self.contact_off[k + 1]);
        StepData {
            step: *step,
            time: *time,
            strain: *strain,
            lees_edwards_offset: *lees_edwards_offset,
            diagnostics: diagnostics.unwrap_or_default(),
            x,
            y,
            vx,
            vy,
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
            was_active_prev: self.was_prev.get(c0..c1).unwrap_or_default(),
            has_prev: self.has_prev[k],
            dt: self.dt[k],
            episode_start: self
                .starts
                .first()
                .and_then(|s| s.get(c0..c1))
                .unwrap_or_default(),
            episode_known: self.episode_known[k],
            engaged: &self.engaged[self.engaged_off[k]..self.engaged_off[k + 1]],
        }
    }

    /// Episode starts of step `k` at threshold [`SENSITIVITY_THRESHOLDS`]`[t]`, one flag per
    /// contact (meaningful where [`StepData::episode_known`]; empty unless the builder was
    /// asked for [`Inputs::sensitivity_episodes`]).
    pub fn sensitivity_starts(&self, t: usize, k: usize) -> &[bool] {
        self.starts
            .get(1 + t)
            .and_then(|s| s.get(self.contact_off[k]..self.contact_off[k + 1]))
            .unwrap_or_default()
    }

    /// The `steps` frame: one row per step (see the module table).
    pub fn steps_frame(&self) -> Result<DataFrame> {
        let n = self.len();
        let (mut step, mut time, mut strain, mut offset) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        let (mut sweeps, mut residual, mut converged, mut candidates, mut max_ov, mut mean_ov) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        let mut online: [Vec<f64>; 7] = Default::default();
        for s in &self.steps {
            // Destructured field by field: a field added to the schema is a compile error here
            // until it is exported (or named as left out).
            let proto::Step {
                step: k,
                time: t,
                strain: g,
                lees_edwards_offset: d,
                // Per-grain and per-contact columns: the grains and contacts frames.
                grains: _,
                contacts: _,
                solver,
                diagnostics,
                // Not a column: Δt_n is the header's dt in fixed-step runs.
                dt: _,
            } = s;
            let proto::SolverStats {
                sweeps: sw,
                residual: r,
                converged: c,
                candidates: cand,
                max_overlap,
                mean_overlap,
            } = solver.unwrap_or_default();
            let proto::Diagnostics {
                static_xx,
                static_xy,
                static_yy,
                collisional_xx,
                collisional_xy,
                collisional_yy,
                kinetic_energy,
            } = diagnostics.unwrap_or_default();
            step.push(*k);
            time.push(*t);
            strain.push(*g);
            offset.push(*d);
            sweeps.push(sw);
            residual.push(r);
            converged.push(c);
            candidates.push(cand);
            max_ov.push(max_overlap);
            mean_ov.push(mean_overlap);
            for (column, v) in online.iter_mut().zip([
                static_xx,
                static_xy,
                static_yy,
                collisional_xx,
                collisional_xy,
                collisional_yy,
                kinetic_energy,
            ]) {
                column.push(v);
            }
        }
        let [sxx, sxy, syy, cxx, cxy, cyy, ke] = online;
        DataFrame::new(
            n,
            vec![
                col::<UInt64Type>("step", step),
                col::<Float64Type>("time", time),
                col::<Float64Type>("strain", strain),
                col::<Float64Type>("lees_edwards_offset", offset),
                col::<UInt32Type>(
                    "contacts",
                    self.contact_off
                        .windows(2)
                        .map(|w| u32::try_from(w[1] - w[0]).unwrap_or(u32::MAX))
                        .collect(),
                ),
                col::<UInt32Type>("solver_sweeps", sweeps),
                col::<Float64Type>("solver_residual", residual),
                BooleanChunked::from_iter_values("solver_converged".into(), converged.into_iter())
                    .into_series()
                    .into_column(),
                col::<UInt32Type>("solver_candidates", candidates),
                col::<Float64Type>("max_overlap", max_ov),
                col::<Float64Type>("mean_overlap", mean_ov),
                col::<Float64Type>("online_static_xx", sxx),
                col::<Float64Type>("online_static_xy", sxy),
                col::<Float64Type>("online_static_yy", syy),
                col::<Float64Type>("online_collisional_xx", cxx),
                col::<Float64Type>("online_collisional_xy", cxy),
                col::<Float64Type>("online_collisional_yy", cyy),
                col::<Float64Type>("online_kinetic_energy", ke),
            ],
        )
        .map_err(AnalysisError::polars("building the steps frame"))
    }

    /// The `grains` frame: one row per grain and step (see the module table).
    pub fn grains_frame(&self) -> Result<DataFrame> {
        let n = self.diameter.len();
        let rows = n * self.len();
        let per_step_u64 = |get: &dyn Fn(&proto::Step) -> u64| {
            let mut v = Vec::with_capacity(rows);
            for s in &self.steps {
                v.extend(std::iter::repeat_n(get(s), n));
            }
            v
        };
        let per_step_f64 = |get: &dyn Fn(&proto::Step) -> f64| {
            let mut v = Vec::with_capacity(rows);
            for s in &self.steps {
                v.extend(std::iter::repeat_n(get(s), n));
            }
            v
        };
        let repeat = |c: &[f64]| {
            let mut v = Vec::with_capacity(rows);
            for _ in &self.steps {
                v.extend_from_slice(c);
            }
            v
        };
        // The steps' grain columns end to end, destructured field by field (a field added to
        // the schema is a compile error here until it is exported).
        let mut all = proto::Grains::default();
        for s in &self.steps {
            let proto::Grains {
                x,
                y,
                vx,
                vy,
                derived_positions: _,
            } = s.grains.as_ref().unwrap_or(NO_GRAINS);
            all.x.extend_from_slice(x);
            all.y.extend_from_slice(y);
            all.vx.extend_from_slice(vx);
            all.vy.extend_from_slice(vy);
        }
        let proto::Grains {
            x,
            y,
            vx,
            vy,
            derived_positions: _,
        } = all;
        let ids: Vec<u32> = (0..n as u32).collect();
        let mut g_id = Vec::with_capacity(rows);
        for _ in &self.steps {
            g_id.extend_from_slice(&ids);
        }
        DataFrame::new(
            rows,
            vec![
                col::<UInt64Type>("step", per_step_u64(&|s| s.step)),
                col::<Float64Type>("time", per_step_f64(&|s| s.time)),
                col::<Float64Type>("strain", per_step_f64(&|s| s.strain)),
                col::<UInt32Type>("grain", g_id),
                col::<Float64Type>("diameter", repeat(&self.diameter)),
                col::<Float64Type>("mass", repeat(&self.mass)),
                col::<Float64Type>("x", x),
                col::<Float64Type>("y", y),
                col::<Float64Type>("vx", vx),
                col::<Float64Type>("vy", vy),
            ],
        )
        .map_err(AnalysisError::polars("building the grains frame"))
    }

    /// The `contacts` frame: one row per active contact and step (see the module table).
    pub fn contacts_frame(&self) -> Result<DataFrame> {
        let rows = self.contact_rows();
        fn contacts(s: &proto::Step) -> &proto::Contacts {
            s.contacts.as_ref().unwrap_or(NO_CONTACTS)
        }
        let mut c_step = Vec::with_capacity(rows);
        // The steps' contact columns end to end, destructured field by field (a field added
        // to the schema is a compile error here until it is exported).
        let mut all = proto::Contacts::default();
        for s in &self.steps {
            let proto::Contacts {
                i,
                j,
                nx,
                ny,
                gap,
                impulse,
                normal_velocity_pre,
                image_x,
                image_y,
                derived_geometry: _,
            } = contacts(s);
            c_step.extend(std::iter::repeat_n(s.step, i.len()));
            all.i.extend_from_slice(i);
            all.j.extend_from_slice(j);
            all.nx.extend_from_slice(nx);
            all.ny.extend_from_slice(ny);
            all.gap.extend_from_slice(gap);
            all.impulse.extend_from_slice(impulse);
            all.normal_velocity_pre
                .extend_from_slice(normal_velocity_pre);
            all.image_x.extend_from_slice(image_x);
            all.image_y.extend_from_slice(image_y);
        }
        let proto::Contacts {
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
            derived_geometry: _,
        } = all;
        // Per contact: the flag where its history is known, null elsewhere (and everywhere
        // when the builder did not compute it).
        let flags = |v: &'_ [bool], known: &'_ [bool]| -> Vec<Option<bool>> {
            if v.len() != rows {
                return vec![None; rows];
            }
            (0..self.len())
                .flat_map(|k| {
                    let known = known[k];
                    v[self.contact_off[k]..self.contact_off[k + 1]]
                        .iter()
                        .map(move |&w| known.then_some(w))
                })
                .collect()
        };
        let was_prev = flags(&self.was_prev, &self.has_prev);
        let starts = flags(
            self.starts.first().map_or(&[][..], |s| &s[..]),
            &self.episode_known,
        );
        DataFrame::new(
            rows,
            vec![
                col::<UInt64Type>("step", c_step),
                col::<UInt32Type>("i", i),
                col::<UInt32Type>("j", j),
                col::<Float64Type>("nx", nx),
                col::<Float64Type>("ny", ny),
                col::<Float64Type>("gap", gap),
                col::<Float64Type>("impulse", impulse),
                col::<Float64Type>("normal_velocity_pre", normal_velocity_pre),
                col::<Int32Type>("image_x", image_x),
                col::<Int32Type>("image_y", image_y),
                BooleanChunked::from_iter_options("was_active_prev".into(), was_prev.into_iter())
                    .into_series()
                    .into_column(),
                BooleanChunked::from_iter_options("episode_start".into(), starts.into_iter())
                    .into_series()
                    .into_column(),
            ],
        )
        .map_err(AnalysisError::polars("building the contacts frame"))
    }
}

/// Builds [`Batch`]es from decoded steps, remembering the last step's contact pairs and the
/// open collision episodes so that `was_active_prev` and `episode_start` are right across
/// chunk boundaries. It computes what its [`Inputs`] name ([`Default`]: everything).
pub struct FrameBuilder {
    /// What to compute besides the recorded columns.
    inputs: Inputs,
    /// Step index of the remembered contacts.
    prev_step: Option<u64>,
    /// The previous step's contact partners.
    prev: Adjacency,
    /// Episode trackers: the chosen threshold, then [`SENSITIVITY_THRESHOLDS`] (as `inputs`
    /// asks), created at the first batch (the thresholds are in σ of the run).
    episodes: Option<EpisodeTrackers>,
    /// The current step's contact keys, shared by the trackers.
    pairs: StepPairs,
    /// Diameters and masses of the header, shared by the batches.
    grains: Option<GrainConstants>,
}

impl Default for FrameBuilder {
    fn default() -> Self {
        Self::new(Inputs::ALL)
    }
}

/// The contact partners of each grain of one step: for grain i, the j > i it touches
/// (`partner[start[i]..start[i + 1]]`), built by a counting sort over the contact list.
#[derive(Debug, Default)]
pub(crate) struct Adjacency {
    start: Vec<u32>,
    partner: Vec<u32>,
    /// Scratch for the counting sort.
    fill: Vec<u32>,
}

impl Adjacency {
    /// Rebuilds from the pairs (ci[k], cj[k]), ci < cj < n.
    pub(crate) fn build(&mut self, n: usize, ci: &[u32], cj: &[u32]) {
        self.start.clear();
        self.start.resize(n + 1, 0);
        for &i in ci {
            self.start[i as usize + 1] += 1;
        }
        for k in 0..n {
            self.start[k + 1] += self.start[k];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..n]);
        self.partner.clear();
        self.partner.resize(ci.len(), 0);
        for (&i, &j) in ci.iter().zip(cj) {
            let f = &mut self.fill[i as usize];
            self.partner[*f as usize] = j;
            *f += 1;
        }
    }

    /// Whether (i, j), i < j, is among the pairs.
    pub(crate) fn contains(&self, i: u32, j: u32) -> bool {
        let i = i as usize;
        let (a, b) = (self.start[i] as usize, self.start[i + 1] as usize);
        self.partner[a..b].contains(&j)
    }
}

/// Diameters and masses of the grains (shared by every batch of a run).
type GrainConstants = (Arc<[f64]>, Arc<[f64]>);

impl FrameBuilder {
    /// A builder computing `inputs` (the union of the observables' [`Inputs`]).
    pub fn new(inputs: Inputs) -> Self {
        Self {
            inputs,
            prev_step: None,
            prev: Adjacency::default(),
            episodes: None,
            pairs: StepPairs::default(),
            grains: None,
        }
    }

    /// Checks the steps of one chunk (in step order) against the header and attaches
    /// `was_active_prev` to every contact.
    pub fn build(&mut self, mut steps: Vec<proto::Step>, ctx: &RunContext) -> Result<Batch> {
        let n = ctx.n;
        let bad = |step: u64, what: String| AnalysisError::BadStep {
            path: ctx.path.clone(),
            step,
            what,
        };
        let ns = steps.len();
        let nc_total: usize = steps
            .iter()
            .map(|s| s.contacts.as_ref().map_or(0, |c| c.i.len()))
            .sum();
        let Inputs {
            // Read through `self.inputs.reads_contacts()` by the reader; the builder checks
            // and indexes what it was handed (nothing when the contacts were not decoded).
            contacts: _,
            previous_contacts,
            episodes: _,
            sensitivity_episodes,
        } = self.inputs;
        let mut was_prev = Vec::with_capacity(if previous_contacts { nc_total } else { 0 });
        let mut has_prev = Vec::with_capacity(ns);
        let mut contact_off = Vec::with_capacity(ns + 1);
        contact_off.push(0);
        let episodes = self.episodes.get_or_insert_with(|| {
            let chosen = std::iter::once(ctx.opts.episode_threshold);
            let sensitivity = SENSITIVITY_THRESHOLDS.iter().copied();
            let thresholds: Vec<f64> = match (self.inputs.episodes, sensitivity_episodes) {
                (_, true) => chosen.chain(sensitivity).collect(),
                (true, false) => chosen.collect(),
                (false, false) => Vec::new(),
            };
            EpisodeTrackers::new(thresholds.into_iter().map(|eps| eps * ctx.sigma))
        });
        let mut starts: Vec<Vec<bool>> = (0..episodes.len())
            .map(|_| Vec::with_capacity(nc_total))
            .collect();
        let mut episode_known = Vec::with_capacity(ns);
        let mut dt = Vec::with_capacity(ns);
        let mut engaged = Vec::with_capacity(nc_total);
        let mut engaged_off = Vec::with_capacity(ns + 1);
        engaged_off.push(0);
        for s in &mut steps {
            let g = s.grains.get_or_insert_default();
            if [g.x.len(), g.y.len(), g.vx.len(), g.vy.len()]
                .iter()
                .any(|&l| l != n)
            {
                return Err(bad(
                    s.step,
                    format!(
                        "grain columns have lengths x {}, y {}, vx {}, vy {}; the header says {n} grains",
                        g.x.len(),
                        g.y.len(),
                        g.vx.len(),
                        g.vy.len()
                    ),
                ));
            }
            let c = s.contacts.get_or_insert_default();
            let k = c.i.len();
            if [
                c.j.len(),
                c.nx.len(),
                c.ny.len(),
                c.gap.len(),
                c.impulse.len(),
                c.normal_velocity_pre.len(),
                c.image_x.len(),
                c.image_y.len(),
            ]
            .iter()
            .any(|&l| l != k)
            {
                return Err(bad(s.step, "contact columns differ in length".into()));
            }
            if let Some(p) =
                c.i.iter()
                    .zip(&c.j)
                    .position(|(&i, &j)| i >= j || j as usize >= n)
            {
                return Err(bad(
                    s.step,
                    format!(
                        "contact {p} has grains ({}, {}): expected i < j < {n}",
                        c.i[p], c.j[p]
                    ),
                ));
            }
            if previous_contacts {
                let known = s.step > 0 && self.prev_step == Some(s.step - 1);
                has_prev.push(known);
                if known {
                    was_prev.extend(
                        c.i.iter()
                            .zip(&c.j)
                            .map(|(&i, &j)| self.prev.contains(i, j)),
                    );
                } else {
                    was_prev.extend(std::iter::repeat_n(false, k));
                }
                self.prev.build(n, &c.i, &c.j);
                self.prev_step = Some(s.step);
            } else {
                has_prev.push(false);
            }
            contact_off.push(contact_off.last().copied().unwrap_or(0) + k);
            // Collision episodes, from the end-of-step positions.
            let state = State {
                step: s.step,
                x: &g.x,
                y: &g.y,
                lees_edwards_offset: s.lees_edwards_offset,
                diameter: &ctx.diameter,
                bx: ctx.bx,
            };
            if episodes.is_empty() {
                episode_known.push(false);
            } else {
                self.pairs.build(&c.i, &c.j);
                // Engaged: the step's contacts ∪ the episodes open at its end (chosen ε).
                let known = episodes.advance(&state, &self.pairs, &mut starts, &mut engaged);
                episode_known.push(known);
            }
            engaged_off.push(engaged.len());
            // Δt_n of adaptive runs; fixed-step runs record 0 (the header's dt).
            dt.push(if s.dt > 0.0 { s.dt } else { ctx.dt });
        }
        let (diameter, mass) = self
            .grains
            .get_or_insert_with(|| (ctx.diameter.clone().into(), ctx.mass.clone().into()))
            .clone();
        Ok(Batch {
            steps,
            contact_off,
            was_prev,
            has_prev,
            dt,
            starts,
            episode_known,
            engaged,
            engaged_off,
            diameter,
            mass,
        })
    }
}
